//! Fuzzes a whole robot on its link (`service::Robot`, the image's serving
//! code) with gain updates and key sets, on a NOR flash in memory, the
//! robot running signed certified gains (sequence 5) and trusting one key
//! (epoch 1, fleet `fuzz`).
//!
//! Input with a first byte other than 0xA5 and 0xA6: an arbitrary byte
//! stream on the UART. Nothing panics, every answer encodes and decodes
//! back, a frame read in place is answered as the frame decoded whole,
//! and since no input can hold a signature of the trusted key, the
//! running gains, the keys and the flash never change.
//!
//! Input with its first byte 0xA5 (rare, since signing and checking take
//! milliseconds): the rest is a candidate gain blob that
//! the target signs with the trusted key (sequence from the second byte)
//! and streams in chunks (size from the third byte) through the link. If
//! the robot installs it, it runs exactly that blob with that sequence, the
//! sequence is above 5, and a reboot from the flash runs it too; if it
//! refuses it, the running gains and the flash are unchanged.
//!
//! Input with its first byte 0xA6: the rest is a candidate key store that
//! the target signs as a key set with the trusted key and streams through
//! the link. If the robot takes it, it trusts exactly those keys, a
//! reboot from the flash trusts them too, and the key set is the fleet's
//! and of a higher epoch; if it refuses it, nothing changes.
#![no_main]

use embedded_storage::nor_flash::{ErrorType, NorFlash, NorFlashErrorKind, ReadNorFlash};
use flocktune_firmware::deploy::blob::{certify, decode, encode, MAX_BLOB_LEN};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::slots::{Layout, SlotId, Slots};
use flocktune_firmware::deploy::trust::{
    seal, FleetId, PublicKey, TrustedKeys, MAX_SIGNED_KEY_SET_LEN, MAX_SIGNED_LEN,
};
use flocktune_firmware::link::service::Robot;
use flocktune_firmware::link::{self, FrameReader, MAX_HOST_WIRE, MAX_ROBOT_WIRE, ROBOT_SCRATCH};
use flocktune_shared::certificate::{ScenarioFacts, ScenarioTrials, SubjectDigest};
use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions, UpdateRule};
use flocktune_shared::frame::{HostFrame, RobotFrame};
use flocktune_shared::robot::Disturbance;
use flocktune_shared::update::{UpdateReply, UpdateRequest, UPDATE_CHUNK};
use flocktune_shared::{Certificate, FlockParams, GainRecord, Gains, RobotModel};
use libfuzzer_sys::fuzz_target;

const SECTOR: usize = 4096;

/// Slots A and B, key sectors A and B.
const LAYOUT: Layout =
    Layout { gains: [0, SECTOR as u32], keys: [2 * SECTOR as u32, 3 * SECTOR as u32], len: SECTOR as u32 };

/// Four sectors of NOR flash in memory.
#[derive(Clone, PartialEq)]
struct RamFlash(Vec<u8>);

impl ErrorType for RamFlash {
    type Error = NorFlashErrorKind;
}

impl ReadNorFlash for RamFlash {
    const READ_SIZE: usize = 1;
    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), Self::Error> {
        let o = offset as usize;
        bytes.copy_from_slice(self.0.get(o..o + bytes.len()).ok_or(NorFlashErrorKind::OutOfBounds)?);
        Ok(())
    }
    fn capacity(&self) -> usize {
        self.0.len()
    }
}

impl NorFlash for RamFlash {
    const WRITE_SIZE: usize = 4;
    const ERASE_SIZE: usize = SECTOR;
    fn erase(&mut self, from: u32, to: u32) -> Result<(), Self::Error> {
        self.0.get_mut(from as usize..to as usize).ok_or(NorFlashErrorKind::OutOfBounds)?.fill(0xFF);
        Ok(())
    }
    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), Self::Error> {
        let o = offset as usize;
        let mem = self.0.get_mut(o..o + bytes.len()).ok_or(NorFlashErrorKind::OutOfBounds)?;
        mem.iter_mut().zip(bytes).for_each(|(m, b)| *m &= b);
        Ok(())
    }
}

type FuzzRobot = Robot<RamFlash, 8, 2>;

fn running(robot: &FuzzRobot) -> Option<(SlotId, GainRecord, Option<u32>)> {
    robot.running().map(|(s, o)| (*s, o.blob.record().clone(), o.signer.sequence()))
}

fn same(
    a: &Option<(SlotId, GainRecord, Option<u32>)>,
    b: &Option<(SlotId, GainRecord, Option<u32>)>,
) -> bool {
    // Records compared with the fitness by its bits (NaN is unknown).
    let key = |r: &Option<(SlotId, GainRecord, Option<u32>)>| {
        r.as_ref().map(|(s, g, q)| (*s, g.fitness.to_bits(), GainRecord { fitness: 0.0, ..g.clone() }, *q))
    };
    key(a) == key(b)
}

fn certified() -> GainRecord {
    let record = GainRecord {
        dimension: 2,
        agents: 45,
        params: FlockParams::PAPER,
        gains: Gains::paper(45).unwrap(),
        scenario: heapless::String::try_from("paper-free").unwrap(),
        fitness: 0.17,
        seed: 1,
        robot: RobotModel::PAPER,
        safety: None,
        world: None,
        certificate: None,
    };
    let trials = ScenarioTrials {
        scenario: heapless::String::try_from("paper-free").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 0 },
        steps: 400,
        trials: 100,
        seed: 1,
        trials_with_contacts: 0,
        trials_with_obstacle_entries: 0,
        worst_separation: 1.5,
        worst_clearance: None,
    };
    let certificate = Certificate {
        scenarios: heapless::Vec::from_slice(&[trials]).unwrap(),
        conditions: TrialConditions {
            dt: 0.02,
            update: UpdateRule::Paper,
            target: TargetPull::Linear,
            start: StartRule::Apart,
        },
        disturbance: Disturbance::NONE,
        subject: SubjectDigest([0; 16]),
    };
    certify(record, certificate)
}

fn fleet() -> FleetId {
    FleetId::new("fuzz").unwrap()
}

fn seal_with(pair: &salty::Keypair, blob: &[u8], sequence: u32) -> Option<Vec<u8>> {
    let id = PublicKey(pair.public.to_bytes()).id();
    let mut out = [0u8; MAX_SIGNED_LEN];
    let n = seal(blob, sequence, id, fleet(), |m| pair.sign(m).to_bytes(), &mut out).ok()?;
    Some(out[..n].to_vec())
}

/// `store` (any bytes) as a key set signed by `pair`.
fn key_set_with(pair: &salty::Keypair, store: &[u8]) -> Option<Vec<u8>> {
    if store.len() > 200 {
        return None;
    }
    let mut out = b"FTKR\x01\x00".to_vec();
    out.extend_from_slice(&(store.len() as u16).to_le_bytes());
    out.extend_from_slice(store);
    let signature = pair.sign(&out).to_bytes();
    out.push(1);
    out.extend_from_slice(&PublicKey(pair.public.to_bytes()).id().0);
    out.extend_from_slice(&signature);
    (out.len() <= MAX_SIGNED_KEY_SET_LEN).then_some(out)
}

/// Answers every frame in `bytes`; each answer must encode and decode back.
fn serve(robot: &mut FuzzRobot, bytes: &[u8]) -> Vec<RobotFrame> {
    let mut reader: FrameReader<MAX_HOST_WIRE> = FrameReader::new();
    let mut replies = Vec::new();
    for &b in bytes {
        let Some(received) = reader.push(b) else { continue };
        let mut copy: Option<Vec<u8>> = received.as_ref().ok().map(|b| b.to_vec());
        // Read in place, as the image does, and decoded whole: one answer.
        let mut twin = robot.clone();
        let reply = match received.and_then(link::decode_view) {
            Ok(view) => robot.handle_view(&view),
            Err(_) => FuzzRobot::bad_frame(),
        };
        let decoded = match copy.as_mut().map(|b| link::decode::<HostFrame>(b)) {
            Some(Ok(frame)) => twin.handle(&frame),
            _ => FuzzRobot::bad_frame(),
        };
        assert_eq!(reply, decoded, "a frame read in place is answered otherwise");
        let (mut scratch, mut wire) = ([0u8; ROBOT_SCRATCH], [0u8; MAX_ROBOT_WIRE]);
        let n = link::encode(&reply, &mut scratch, &mut wire).expect("every answer fits");
        let back: RobotFrame = link::decode(&mut wire[..n - 1]).expect("decodes back");
        assert_eq!(back, reply);
        replies.push(reply);
    }
    replies
}

fn frame(request: UpdateRequest) -> Vec<u8> {
    let (mut scratch, mut wire) = ([0u8; 512], [0u8; MAX_HOST_WIRE]);
    let n = link::encode(&HostFrame::Update { id: 1, request }, &mut scratch, &mut wire).unwrap();
    wire[..n].to_vec()
}

/// The key, and the robot booted on the certified gains with sequence 5
/// and its flash (made once: booting checks a signature).
fn setup() -> &'static (salty::Keypair, TrustedKeys, FuzzRobot, RamFlash) {
    static SETUP: std::sync::OnceLock<(salty::Keypair, TrustedKeys, FuzzRobot, RamFlash)> =
        std::sync::OnceLock::new();
    SETUP.get_or_init(|| {
        let pair = salty::Keypair::from(&[7u8; 32]);
        let keys = TrustedKeys::new(&[PublicKey(pair.public.to_bytes())], fleet(), 1, 1, GainPolicy::DEFAULT)
            .unwrap();
        let mut blob = [0u8; MAX_BLOB_LEN];
        let n = encode(&certified(), &mut blob).unwrap();
        let mut slots = Slots::new(RamFlash(vec![0xFF; 4 * SECTOR]), LAYOUT).unwrap();
        slots.install_keys(SlotId::A, &keys).unwrap();
        slots.install(SlotId::A, &seal_with(&pair, &blob[..n], 5).unwrap(), Some(&keys)).unwrap();
        let flash = slots.clone().into_flash();
        let robot = FuzzRobot::boot(slots).unwrap();
        (pair, keys, robot, flash)
    })
}

fuzz_target!(|data: &[u8]| {
    let (pair, keys, booted, flash_before) = setup();
    let mut robot = booted.clone();
    let before = running(&robot);
    let Some((&mode, rest)) = data.split_first() else { return };

    if mode != 0xA5 && mode != 0xA6 {
        serve(&mut robot, rest);
        assert!(same(&running(&robot), &before), "an unsigned input changed the running gains");
        assert_eq!(robot.keys().map(|(_, k)| k), Some(keys), "an unsigned input changed the keys");
        assert!(robot.into_slots().into_flash() == *flash_before, "an unsigned input changed the flash");
        return;
    }
    if mode == 0xA6 {
        let Some(set) = key_set_with(pair, rest) else { return };
        let mut stream = frame(UpdateRequest::Begin { len: set.len() as u16 });
        for (i, piece) in set.chunks(UPDATE_CHUNK).enumerate() {
            let data = heapless::Vec::from_slice(piece).unwrap();
            stream.extend(frame(UpdateRequest::Chunk { offset: (i * UPDATE_CHUNK) as u16, data }));
        }
        stream.extend(frame(UpdateRequest::Commit));
        let replies = serve(&mut robot, &stream);
        match replies.last() {
            Some(RobotFrame::Update { reply: UpdateReply::KeysInstalled { epoch, .. }, .. }) => {
                let new = TrustedKeys::read(rest).expect("taken, so valid").expect("not erased");
                assert!(*epoch > 1 && new.epoch() == *epoch && new.fleet() == fleet());
                assert_eq!(robot.keys().map(|(_, k)| k), Some(&new));
                let rebooted = FuzzRobot::boot(robot.into_slots()).unwrap();
                assert_eq!(rebooted.keys().map(|(_, k)| k), Some(&new), "the new keys after a reboot");
            }
            _ => {
                assert_eq!(robot.keys().map(|(_, k)| k), Some(keys), "a refused key set changed the keys");
                assert!(
                    robot.into_slots().into_flash() == *flash_before,
                    "a refused key set changed the flash"
                );
            }
        }
        return;
    }

    let [sequence, chunk, candidate @ ..] = rest else { return };
    let Some(signed) = seal_with(pair, candidate, u32::from(*sequence)) else { return };
    let size = usize::from(*chunk) % UPDATE_CHUNK + 1;
    let mut stream = frame(UpdateRequest::Begin { len: signed.len() as u16 });
    for (i, piece) in signed.chunks(size).enumerate() {
        let data = heapless::Vec::from_slice(piece).unwrap();
        stream.extend(frame(UpdateRequest::Chunk { offset: (i * size) as u16, data }));
    }
    stream.extend(frame(UpdateRequest::Commit));
    let replies = serve(&mut robot, &stream);
    match replies.last() {
        Some(RobotFrame::Update { reply: UpdateReply::Installed { sequence: s, .. }, .. }) => {
            assert_eq!(*s, u32::from(*sequence));
            assert!(*s > 5, "sequence {s} installed over 5");
            let (_, record, seq) = running(&robot).expect("runs the update");
            let expected = decode(candidate).expect("installed, so valid");
            assert!(same(
                &Some((SlotId::B, record, seq)),
                &Some((SlotId::B, expected.record().clone(), Some(*s)))
            ));
            let flash = robot.into_slots().into_flash();
            let rebooted = FuzzRobot::boot(Slots::new(flash, LAYOUT).unwrap()).unwrap();
            assert_eq!(running(&rebooted).map(|r| r.2), Some(Some(*s)));
        }
        _ => {
            assert!(same(&running(&robot), &before), "a refused update changed the running gains");
            assert!(robot.into_slots().into_flash() == *flash_before, "a refused update changed the flash");
        }
    }
});
