//! Serial framing of the link's messages: exact bytes, round trips, rejections.

use flocktune_firmware::link::{
    decode, decode_view, encode, FrameReader, HostView, LinkError, HOST_SCRATCH, MAX_HOST_WIRE,
    MAX_ROBOT_WIRE,
};
use flocktune_shared::frame::{
    ControlFrame, ControlStatus, HostFrame, ObstacleFrame, RobotFrame, SenseFrame, SentStateFrame, StateFrame,
};
use flocktune_shared::update::{KeySetRefusal, Mismatch, UpdateRefusal, UpdateReply, UpdateRequest};
use flocktune_shared::verdict::Uncertified;
use proptest::prelude::*;

mod common;

fn sense() -> SenseFrame {
    SenseFrame {
        seq: 7,
        dimension: 2,
        own: StateFrame { q: [1.0, 2.0, 0.0], p: [0.5, 0.0, 0.0] },
        target: StateFrame { q: [100.0, 135.0, 0.0], p: [35.0, -35.0, 0.0] },
        neighbours: [StateFrame { q: [4.0, 2.0, 0.0], p: [0.0; 3] }].into_iter().collect(),
        obstacles: [ObstacleFrame::Sphere { centre: [260.0, 135.0, 0.0], radius: 20.0 }]
            .into_iter()
            .collect(),
    }
}

fn control() -> ControlFrame {
    ControlFrame {
        seq: 7,
        u: [-1.5, 2.25, 0.0],
        status: ControlStatus::Ok,
        dropped_neighbours: 0,
        dropped_obstacles: 1,
    }
}

fn wire<T: serde::Serialize>(msg: &T) -> Vec<u8> {
    let mut scratch = vec![0u8; HOST_SCRATCH];
    let mut out = vec![0u8; MAX_HOST_WIRE];
    let n = encode(msg, &mut scratch, &mut out).unwrap();
    out[..n].to_vec()
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect::<Vec<_>>().join(" ")
}

fn sense_frame() -> HostFrame {
    HostFrame::Sense(sense())
}

fn control_frame() -> RobotFrame {
    RobotFrame::Control(control())
}

/// The exact bytes on the wire (see `docs/wire-format.md`; the CRC and
/// COBS worked out independently of this code, with Python's zlib).
#[test]
fn golden_bytes() {
    assert_eq!(hex(&wire(&sense_frame())), GOLDEN_SENSE);
    // Rule S15: the same frame's neighbour with the acceleration it sent,
    // and a second that sent none.
    let mut sending = SenseFrame {
        seq: 7,
        dimension: 2,
        own: sense().own,
        target: sense().target,
        neighbours: heapless::Vec::new(),
        obstacles: sense().obstacles,
    };
    let states = [
        StateFrame { q: [4.0, 2.0, 0.0], p: [0.0; 3] },
        StateFrame { q: [-3.0, 0.0, 0.0], p: [1.0, 0.0, 0.0] },
    ];
    sending.neighbours.push(SentStateFrame { state: states[0], sent: Some([-2.5, 1.0, 0.0]) }).unwrap();
    sending.neighbours.push(SentStateFrame { state: states[1], sent: None }).unwrap();
    assert_eq!(hex(&wire(&HostFrame::SenseSending(sending))), GOLDEN_SENSE_SENDING);
    assert_eq!(hex(&wire(&control_frame())), GOLDEN_CONTROL);
    let chunk = HostFrame::Update {
        id: 5,
        request: UpdateRequest::Chunk { offset: 64, data: heapless::Vec::from_slice(&[1, 2, 3]).unwrap() },
    };
    assert_eq!(hex(&wire(&chunk)), "0d 01 05 01 40 03 01 02 03 5d 8d 57 d0 00");
    let rollback = RobotFrame::Update {
        id: 5,
        reply: UpdateReply::Refused(UpdateRefusal::Rollback { running: 2, offered: 1 }),
    };
    assert_eq!(hex(&wire(&rollback)), "0b 01 05 02 0b 02 01 08 88 13 51 00");
    let weak = RobotFrame::Update {
        id: 5,
        reply: UpdateReply::Refused(UpdateRefusal::NotCertified(Uncertified::TooFewTrials {
            trials: 1,
            required: 100,
        })),
    };
    assert_eq!(hex(&wire(&weak)), GOLDEN_WEAK);
    let keys = RobotFrame::Update {
        id: 5,
        reply: UpdateReply::KeysInstalled { sector: 1, epoch: 3, gains_kept: false },
    };
    assert_eq!(hex(&wire(&keys)), GOLDEN_KEYS);
}

/// `NotCertified(TooFewTrials { 1, 100 })` and `KeysInstalled { 1, 3, false }`
/// on the wire (CRC and COBS worked out with Python's zlib).
const GOLDEN_WEAK: &str = "0c 01 05 02 0a 04 01 64 a1 ca 66 2a 00";
const GOLDEN_KEYS: &str = "06 01 05 03 01 03 05 6c 6b 24 8a 00";

const GOLDEN_SENSE: &str = "01 03 07 02 01 03 80 3f 01 01 02 40 01 01 01 01 01 01 02 3f 01 01 01 01 01 01 01 01 01 03 c8 42 01 03 07 43 01 01 01 01 01 03 0c 42 01 03 0c c2 01 01 01 02 01 01 03 80 40 01 01 02 40 01 01 01 01 01 01 01 01 01 01 01 01 01 01 01 02 01 01 01 03 82 43 01 03 07 43 01 01 01 01 01 07 a0 41 a4 97 9c 2c 00";
const GOLDEN_SENSE_SENDING: &str = "04 02 07 02 01 03 80 3f 01 01 02 40 01 01 01 01 01 01 02 3f 01 01 01 01 01 01 01 01 01 03 c8 42 01 03 07 43 01 01 01 01 01 03 0c 42 01 03 0c c2 01 01 01 02 02 01 03 80 40 01 01 02 40 01 01 01 01 01 01 01 01 01 01 01 01 01 01 01 02 01 01 03 20 c0 01 03 80 3f 01 01 01 01 01 03 40 c0 01 01 01 01 01 01 01 01 01 03 80 3f 01 01 01 01 01 01 01 01 02 01 01 01 03 82 43 01 03 07 43 01 01 01 01 01 07 a0 41 61 94 1b 2b 00";
const GOLDEN_CONTROL: &str = "01 02 07 01 03 c0 bf 01 03 10 40 01 01 01 01 01 06 01 eb cb d1 dd 00";

/// Each update message's variant on the wire: the numbering is part of the
/// format, so new variants go at the end (`docs/wire-format.md`).
#[test]
fn update_numbering_is_pinned() {
    let index = |bytes: &[u8]| bytes[0];
    let mut buf = [0u8; 80];
    let requests = [
        UpdateRequest::Begin { len: 1 },
        UpdateRequest::Chunk { offset: 0, data: heapless::Vec::new() },
        UpdateRequest::Status,
        UpdateRequest::Commit,
    ];
    for (i, r) in requests.iter().enumerate() {
        assert_eq!(index(postcard::to_slice(r, &mut buf).unwrap()), i as u8, "{r:?}");
    }
    let refusals = [
        UpdateRefusal::NotBegun,
        UpdateRefusal::TooLong { max: 1 },
        UpdateRefusal::OutOfOrder { expected: 1 },
        UpdateRefusal::Conflict { at: 1 },
        UpdateRefusal::Incomplete { received: 0, len: 1 },
        UpdateRefusal::NoKeys,
        UpdateRefusal::NotSigned,
        UpdateRefusal::UntrustedKey,
        UpdateRefusal::BadSignature,
        UpdateRefusal::InvalidBlob,
        UpdateRefusal::NotCertified(Uncertified::NoCertificate),
        UpdateRefusal::Rollback { running: 1, offered: 1 },
        UpdateRefusal::Incompatible(Mismatch::Agents),
        UpdateRefusal::Flash,
        UpdateRefusal::OtherFleet,
        UpdateRefusal::KeySet(KeySetRefusal::Malformed),
        UpdateRefusal::Unrunnable,
        UpdateRefusal::UnsupportedVersion { version: 1 },
    ];
    for (i, r) in refusals.iter().enumerate() {
        assert_eq!(index(postcard::to_slice(r, &mut buf).unwrap()), i as u8, "{r:?}");
    }
    let replies = [
        UpdateReply::Progress { received: 0, len: 0 },
        UpdateReply::Installed { slot: 0, sequence: 0 },
        UpdateReply::Refused(UpdateRefusal::Flash),
        UpdateReply::KeysInstalled { sector: 0, epoch: 0, gains_kept: false },
    ];
    for (i, r) in replies.iter().enumerate() {
        assert_eq!(index(postcard::to_slice(r, &mut buf).unwrap()), i as u8, "{r:?}");
    }
}

/// Each status's varint on the wire: the numbering is part of the format,
/// so a new status goes at the end (`docs/wire-format.md`).
#[test]
fn status_numbering_is_pinned() {
    let all = [
        ControlStatus::Ok,
        ControlStatus::NonFiniteInput,
        ControlStatus::Overflow,
        ControlStatus::NoGains,
        ControlStatus::BadDimension,
        ControlStatus::BadFrame,
        ControlStatus::Filtered,
        ControlStatus::Braking,
    ];
    for (index, status) in all.into_iter().enumerate() {
        let mut buf = [0u8; 4];
        assert_eq!(postcard::to_slice(&status, &mut buf).unwrap(), [index as u8], "{status:?}");
    }
    // The golden control frame with the filter's status (CRC and COBS
    // worked out independently of this code).
    let filtered = ControlFrame { status: ControlStatus::Filtered, ..control() };
    assert_eq!(hex(&wire(&filtered)), "02 07 01 03 c0 bf 01 03 10 40 01 01 01 02 06 06 01 b1 0d 08 fc 00");
    let filtered = RobotFrame::Control(filtered);
    assert_eq!(hex(&wire(&filtered)), "01 02 07 01 03 c0 bf 01 03 10 40 01 01 01 02 06 06 01 59 b7 5c d9 00");
}

#[test]
fn round_trips_through_the_frame_reader() {
    let mut reader: FrameReader<MAX_HOST_WIRE> = FrameReader::new();
    let mut got = Vec::new();
    for b in wire(&sense_frame()).into_iter().chain(wire(&sense_frame())) {
        if let Some(frame) = reader.push(b) {
            got.push(decode::<HostFrame>(frame.unwrap()).unwrap());
        }
    }
    assert_eq!(got, [sense_frame(), sense_frame()]);
    let mut c = wire(&control_frame());
    let n = c.len() - 1;
    assert_eq!(decode::<RobotFrame>(&mut c[..n]).unwrap(), control_frame());
    assert!(wire(&control_frame()).len() <= MAX_ROBOT_WIRE);
}

#[test]
fn each_defect_is_refused() {
    let good = wire(&control_frame());
    let body = |b: &[u8]| b[..b.len() - 1].to_vec();
    let mut flipped = body(&good);
    flipped[5] ^= 0x01;
    assert_eq!(decode::<RobotFrame>(&mut flipped), Err(LinkError::BadCrc));
    assert_eq!(decode::<RobotFrame>(&mut [0x05, 1, 2]), Err(LinkError::Cobs));
    assert_eq!(decode::<RobotFrame>(&mut [0x03, 1, 2]), Err(LinkError::Truncated));
    // A well-framed sense frame is not a robot frame.
    assert_eq!(decode::<RobotFrame>(&mut body(&wire(&sense_frame()))), Err(LinkError::Malformed));
    // A frame longer than the reader's buffer is dropped up to its delimiter.
    let mut small: FrameReader<8> = FrameReader::new();
    let results: Vec<_> = good.iter().filter_map(|&b| small.push(b).map(|r| r.map(|f| f.len()))).collect();
    assert_eq!(results, [Err(LinkError::FrameTooLong)]);
}

/// `decode_view` accepts and refuses what `decode::<HostFrame>` does, and
/// reads the same frame (compared by encoding: NaN is not equal to itself).
fn views_agree(body: &[u8]) {
    let (mut a, mut b) = (body.to_vec(), body.to_vec());
    match (decode::<HostFrame>(&mut a), decode_view(&mut b)) {
        (Ok(HostFrame::Sense(whole)), Ok(HostView::Sense(view))) => {
            assert!(!view.sends());
            assert_eq!(view.neighbours().len(), whole.neighbours.len());
            assert!(view.neighbours().all(|n| n.sent.is_none()));
            assert_eq!(
                postcard::to_allocvec(&view.to_frame()).unwrap(),
                postcard::to_allocvec(&whole).unwrap()
            );
        }
        (Ok(HostFrame::SenseSending(whole)), Ok(HostView::Sense(view))) => {
            assert!(view.sends());
            assert_eq!(view.neighbours().len(), whole.neighbours.len());
            assert_eq!(
                postcard::to_allocvec(&view.to_sending_frame()).unwrap(),
                postcard::to_allocvec(&whole).unwrap()
            );
        }
        (Ok(HostFrame::Update { id, request }), Ok(HostView::Update { id: i, request: r })) => {
            assert_eq!((id, request), (i, r));
        }
        (Err(e), Err(f)) => assert_eq!(e, f),
        (whole, view) => panic!("decode {whole:?}, decode_view {view:?}"),
    }
}

/// A frame's bytes (no delimiter) around any payload.
fn framed(payload: &[u8]) -> Vec<u8> {
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(payload);
    let mut raw = payload.to_vec();
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut out = vec![0u8; cobs::max_encoding_length(raw.len())];
    let n = cobs::try_encode(&raw, &mut out).unwrap();
    out.truncate(n);
    out
}

fn state() -> impl Strategy<Value = StateFrame> {
    // Mostly a flock's values (so the controller gets past its input
    // checks), sometimes any bits at all.
    let x = || prop_oneof![200 => -20.0f32..20.0, 1 => any::<f32>()];
    (prop::array::uniform3(x()), prop::array::uniform3(x())).prop_map(|(q, p)| StateFrame { q, p })
}

fn sense_frames() -> impl Strategy<Value = SenseFrame> {
    let obstacle = prop_oneof![
        (prop::array::uniform3(any::<f32>()), any::<f32>())
            .prop_map(|(centre, radius)| ObstacleFrame::Sphere { centre, radius }),
        (prop::array::uniform3(any::<f32>()), prop::array::uniform3(any::<f32>()))
            .prop_map(|(point, normal)| ObstacleFrame::Wall { point, normal }),
    ];
    (
        any::<u32>(),
        any::<u8>(),
        state(),
        state(),
        prop::collection::vec(state(), 0..=64),
        prop::collection::vec(obstacle, 0..=8),
    )
        .prop_map(|(seq, dimension, own, target, n, o)| SenseFrame {
            seq,
            dimension,
            own,
            target,
            neighbours: n.into_iter().collect(),
            obstacles: o.into_iter().collect(),
        })
}

/// `payload` with `edits` made: bytes replaced, inserted, removed.
fn edit(payload: &mut Vec<u8>, edits: Vec<(prop::sample::Index, u8, u8)>) {
    for (at, byte, kind) in edits {
        let i = at.index(payload.len() + 1);
        match kind {
            0 if i < payload.len() => payload[i] = byte,
            1 => payload.insert(i, byte),
            _ if i < payload.len() => {
                payload.remove(i);
            }
            _ => payload.push(byte),
        }
    }
}

/// A sense frame whose neighbours sent their accelerations (rule S15), some
/// of them none.
fn sending_frames() -> impl Strategy<Value = SenseFrame<SentStateFrame>> {
    let sent = prop_oneof![
        1 => Just(None),
        2 => prop::array::uniform3(prop_oneof![200 => -100.0f32..100.0, 1 => any::<f32>()]).prop_map(Some),
    ];
    (sense_frames(), prop::collection::vec(sent, 64)).prop_map(|(f, sent)| SenseFrame {
        seq: f.seq,
        dimension: f.dimension,
        own: f.own,
        target: f.target,
        neighbours: f
            .neighbours
            .iter()
            .zip(sent)
            .map(|(&state, sent)| SentStateFrame { state, sent })
            .collect(),
        obstacles: f.obstacles,
    })
}

proptest! {
    #[test]
    fn a_view_reads_every_sense_frame_as_decode_does(frame in sense_frames()) {
        let body = |w: Vec<u8>| w[..w.len() - 1].to_vec();
        views_agree(&body(wire(&HostFrame::Sense(frame))));
    }

    #[test]
    fn a_view_reads_every_sending_frame_as_decode_does(frame in sending_frames()) {
        let body = |w: Vec<u8>| w[..w.len() - 1].to_vec();
        views_agree(&body(wire(&HostFrame::SenseSending(frame))));
    }

    #[test]
    fn a_view_refuses_what_decode_refuses_of_sending_frames(frame in sending_frames(), edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..6)) {
        let mut payload = postcard::to_allocvec(&HostFrame::SenseSending(frame)).unwrap();
        edit(&mut payload, edits);
        views_agree(&framed(&payload));
    }

    #[test]
    fn a_responder_answers_a_sending_view_as_it_answers_the_frame(frame in sending_frames(), dimension in 2u8..=3) {
        use flocktune_firmware::link::hil::Responder;
        use flocktune_shared::{FlockParams, Gains};
        let frame = SenseFrame { dimension, ..frame };
        let law = flocktune_firmware::ControlLaw::new(
            FlockParams::PAPER.validate().unwrap(),
            Gains::paper(45).unwrap().validate().unwrap(),
            flocktune_firmware::TargetTerm::Linear,
        );
        let mut body = body_of(&HostFrame::SenseSending(frame.clone()));
        let Ok(HostView::Sense(view)) = decode_view(&mut body) else { panic!("a good frame") };
        let mut direct: Responder<32, 4> = Responder::new(Some(law), None);
        let mut viewed: Responder<32, 4> = Responder::new(Some(law), None);
        let (a, b) = (direct.respond(&frame), viewed.respond_view(&view));
        prop_assert_eq!(postcard::to_allocvec(&a).unwrap(), postcard::to_allocvec(&b).unwrap());
    }

    #[test]
    fn a_view_refuses_what_decode_refuses(frame in sense_frames(), edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..6)) {
        // The payload changed (bytes replaced, inserted, removed), then
        // framed with a right CRC, so the decoders themselves are reached.
        let mut payload = postcard::to_allocvec(&HostFrame::Sense(frame)).unwrap();
        edit(&mut payload, edits);
        views_agree(&framed(&payload));
    }

    #[test]
    fn a_responder_answers_a_view_as_it_answers_the_frame(frame in sense_frames(), dimension in 2u8..=3) {
        use flocktune_firmware::link::hil::Responder;
        use flocktune_shared::{FlockParams, Gains};
        let frame = SenseFrame { dimension, ..frame };
        let law = flocktune_firmware::ControlLaw::new(
            FlockParams::PAPER.validate().unwrap(),
            Gains::paper(45).unwrap().validate().unwrap(),
            flocktune_firmware::TargetTerm::Linear,
        );
        let mut body = body_of(&HostFrame::Sense(frame.clone()));
        let Ok(HostView::Sense(view)) = decode_view(&mut body) else { panic!("a good frame") };
        let mut direct: Responder<32, 4> = Responder::new(Some(law), None);
        let mut viewed: Responder<32, 4> = Responder::new(Some(law), None);
        let (a, b) = (direct.respond(&frame), viewed.respond_view(&view));
        prop_assert_eq!(postcard::to_allocvec(&a).unwrap(), postcard::to_allocvec(&b).unwrap());
    }

    #[test]
    fn a_view_agrees_on_any_payload(payload in prop::collection::vec(any::<u8>(), 0..64)) {
        views_agree(&framed(&payload));
    }
}

#[test]
fn a_view_reads_update_steps_and_refuses_long_or_short_neighbour_lists() {
    for request in [UpdateRequest::Status, UpdateRequest::Commit] {
        views_agree(&body_of(&HostFrame::Update { id: 9, request }));
    }
    // 65 neighbours: one more than a frame carries (a length prefix of 65).
    let mut payload = postcard::to_allocvec(&HostFrame::Sense(sense())).unwrap();
    let at = 1 + 1 + 1 + 24 + 24; // variant, seq 7, dimension, own, target
    assert_eq!(payload[at], 1, "the neighbour count");
    payload[at] = 65;
    payload.splice(at + 1..at + 1, std::iter::repeat_n(0u8, 64 * 24));
    views_agree(&framed(&payload));
    let mut short = framed(&payload);
    assert!(matches!(decode_view(&mut short), Err(LinkError::Malformed)));
    // A count past the bytes there are.
    let mut payload = postcard::to_allocvec(&HostFrame::Sense(sense())).unwrap();
    payload[at] = 3;
    views_agree(&framed(&payload));
}

fn body_of(frame: &HostFrame) -> Vec<u8> {
    let w = wire(frame);
    w[..w.len() - 1].to_vec()
}

#[test]
fn the_controller_only_answers_are_the_frames_they_stand_for_byte_for_byte() {
    use flocktune_firmware::link::{
        encode_controller_answer, ControllerAnswer, MAX_ROBOT_WIRE, ROBOT_SCRATCH,
    };
    use flocktune_shared::update::{UpdateRefusal, UpdateReply};
    let bytes = |a: &ControllerAnswer| {
        let (mut scratch, mut wire) = ([0u8; ROBOT_SCRATCH], [0u8; MAX_ROBOT_WIRE]);
        let n = encode_controller_answer(a, &mut scratch, &mut wire).unwrap();
        wire[..n].to_vec()
    };
    let frame = |f: &RobotFrame| {
        let (mut scratch, mut wire) = ([0u8; ROBOT_SCRATCH], [0u8; MAX_ROBOT_WIRE]);
        let n = encode(f, &mut scratch, &mut wire).unwrap();
        wire[..n].to_vec()
    };
    for id in [0u16, 1, 127, 128, 300, u16::MAX] {
        let refused = RobotFrame::Update { id, reply: UpdateReply::Refused(UpdateRefusal::NoKeys) };
        assert_eq!(bytes(&ControllerAnswer::NoKeys { id }), frame(&refused), "id {id}");
    }
    let c = control();
    assert_eq!(bytes(&ControllerAnswer::Control(c)), frame(&RobotFrame::Control(c)));
}

/// Gains under the sampled filter with the braking check of neighbours
/// that send their accelerations (rule S15), for a robot with limits.
fn filtered_blob(dimension: u8) -> flocktune_firmware::deploy::blob::ValidBlob {
    use flocktune_shared::barriers::{Cooperation, World};
    use flocktune_shared::conditions::UpdateRule;
    use flocktune_shared::{Disturbance, GainRecord, RobotModel, SafetySettings};
    let disturbance = Disturbance { position_noise: 0.01, velocity_noise: 0.02, delay: 1, loss: 0.0 };
    let record = GainRecord {
        dimension,
        robot: RobotModel {
            radius: 0.5,
            max_speed: Some(60.0),
            max_accel: Some(100.0),
            actuator_lag: Some(0.05),
        },
        safety: Some(SafetySettings { margin: 0.2, gamma: 1.0 }),
        world: Some(World {
            dt: 0.02,
            update: UpdateRule::Exact,
            disturbance,
            cooperation: Cooperation::BrakingWithAccelerations,
            sight: None,
        }),
        ..common::record(1)
    };
    let mut out = [0u8; flocktune_firmware::deploy::blob::MAX_BLOB_LEN];
    let n = flocktune_firmware::deploy::blob::encode(&record, &mut out).unwrap();
    flocktune_firmware::deploy::blob::decode(&out[..n]).unwrap()
}

proptest! {
    /// A robot that senses for itself (`Stepwise`: each period begun,
    /// offered what it senses, concluded: the C library's robot) answers
    /// as a responder answers the frames of the same parts, numbered one
    /// after another, bit for bit, over a run of periods (the filter's
    /// recall carried from one to the next), with more neighbours than the
    /// controller holds; and refuses offers and conclusions out of order.
    #[test]
    fn a_robot_sensing_for_itself_answers_as_to_its_frames(
        frames in prop::collection::vec(sending_frames(), 1..8),
        dimension in 2u8..=3,
        filtered in any::<bool>(),
    ) {
        use flocktune_firmware::link::hil::{Responder, StepError, Stepwise};
        let blob = if filtered { filtered_blob(dimension) } else {
            let mut out = [0u8; flocktune_firmware::deploy::blob::MAX_BLOB_LEN];
            let record = flocktune_shared::GainRecord { dimension, ..common::record(1) };
            let n = flocktune_firmware::deploy::blob::encode(&record, &mut out).unwrap();
            flocktune_firmware::deploy::blob::decode(&out[..n]).unwrap()
        };
        let mut framed: Responder<32, 4> = Responder::for_blob(&blob);
        let mut robot: Stepwise<32, 4> = Stepwise::new();
        robot.configure(&blob);
        prop_assert_eq!(robot.conclude(&frames[0].target), Err(StepError::NotBegun));
        for (seq, frame) in (1u32..).zip(frames) {
            let frame = SenseFrame { seq, dimension, ..frame };
            let a = framed.respond(&frame);
            robot.begin(&frame.own).unwrap();
            for n in &frame.neighbours {
                robot.offer_neighbour(n).unwrap();
            }
            for o in &frame.obstacles {
                robot.offer_obstacle(o).unwrap();
            }
            let b = robot.conclude(&frame.target).unwrap();
            prop_assert_eq!(postcard::to_allocvec(&a).unwrap(), postcard::to_allocvec(&b).unwrap());
            prop_assert_eq!(robot.offer_obstacle(&frame.obstacles.first().copied().unwrap_or(ObstacleFrame::Sphere { centre: [0.0; 3], radius: 1.0 })), Err(StepError::NotBegun));
        }
        // Without gains, a period cannot begin.
        let mut idle: Stepwise<32, 4> = Stepwise::new();
        prop_assert_eq!(idle.begin(&StateFrame::default()), Err(StepError::Unanswered(ControlStatus::NoGains)));
    }
}

/// A robot written in place (`Stepwise::init`, for callers whose stack
/// cannot hold one twice) is the robot `Stepwise::new` makes, before and
/// after gains configure it.
#[test]
fn a_robot_written_in_place_is_a_new_one() {
    use flocktune_firmware::link::hil::Stepwise;
    let mut slot = Box::new(core::mem::MaybeUninit::<Stepwise<64, 8>>::uninit());
    let placed = Stepwise::init(&mut slot);
    let mut made: Stepwise<64, 8> = Stepwise::new();
    assert_eq!(format!("{placed:?}"), format!("{made:?}"));
    let blob = filtered_blob(3);
    placed.configure(&blob);
    made.configure(&blob);
    assert_eq!(format!("{placed:?}"), format!("{made:?}"));
}
