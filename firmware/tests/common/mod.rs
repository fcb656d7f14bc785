//! What the trust, slot and update tests share: gain records, and a NOR
//! flash simulator that loses power.
#![allow(dead_code)]

use embedded_storage::nor_flash::{ErrorType, NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash};
use flocktune_firmware::deploy::blob::{certify, encode, MAX_BLOB_LEN};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::slots::Layout;
use flocktune_firmware::deploy::trust::{FleetId, PublicKey, TrustedKeys};
use flocktune_shared::certificate::{ScenarioFacts, ScenarioTrials, SubjectDigest};
use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions, UpdateRule};
use flocktune_shared::robot::Disturbance;
use flocktune_shared::{Certificate, FlockParams, GainRecord, Gains, RobotModel};

/// The paper's 45-robot gains for its robot, unverified; `seed` tells
/// versions apart.
pub fn record(seed: u64) -> GainRecord {
    GainRecord {
        dimension: 2,
        agents: 45,
        params: FlockParams::PAPER,
        gains: Gains::paper(45).unwrap(),
        scenario: heapless::String::try_from("paper-free").unwrap(),
        fitness: 0.25,
        seed,
        robot: RobotModel::PAPER,
        safety: None,
        world: None,
        certificate: None,
    }
}

/// `trials` clean trials on `paper-free`, as the scenario runs.
pub fn free_trials(trials: u32) -> ScenarioTrials {
    ScenarioTrials {
        scenario: heapless::String::try_from("paper-free").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 0 },
        steps: 400,
        trials,
        seed: 1,
        trials_with_contacts: 0,
        trials_with_obstacle_entries: 0,
        worst_separation: 1.5,
        worst_clearance: None,
    }
}

/// A certificate covering `scenarios` (the gains' own first), its trials
/// run as the paper's scenarios run, its subject not yet set.
pub fn covering(scenarios: &[ScenarioTrials]) -> Certificate {
    Certificate {
        scenarios: heapless::Vec::from_slice(scenarios).unwrap(),
        conditions: TrialConditions {
            dt: 0.02,
            update: UpdateRule::Paper,
            target: TargetPull::Linear,
            start: StartRule::Apart,
        },
        disturbance: Disturbance::NONE,
        subject: SubjectDigest([0; 16]),
    }
}

/// A certificate of `trials` clean trials on `paper-free`, as the scenario runs.
pub fn certificate(trials: u32) -> Certificate {
    covering(&[free_trials(trials)])
}

/// [`record`] with a certificate of 100 clean trials bound to it.
pub fn certified(seed: u64) -> GainRecord {
    certify(record(seed), certificate(100))
}

/// `record`'s certificate replaced by `certificate`, bound to it.
pub fn recertified(record: GainRecord, certificate: Certificate) -> GainRecord {
    certify(GainRecord { certificate: None, ..record }, certificate)
}

/// The fleet the tests' robots belong to.
pub fn fleet() -> FleetId {
    FleetId::new("test-fleet").unwrap()
}

/// `keys` trusted for [`fleet`], epoch 1, threshold 1, the default policy.
pub fn trusting_keys(keys: &[PublicKey]) -> TrustedKeys {
    TrustedKeys::new(keys, fleet(), 1, 1, GainPolicy::DEFAULT).unwrap()
}

/// The layout of [`SimFlash`]: slot A, slot B, key sector A, key sector B.
pub const LAYOUT: Layout =
    Layout { gains: [0, SECTOR as u32], keys: [2 * SECTOR as u32, 3 * SECTOR as u32], len: SECTOR as u32 };

/// `record` as a gain blob.
pub fn encoded(record: &GainRecord) -> Vec<u8> {
    let mut out = [0u8; MAX_BLOB_LEN];
    let n = encode(record, &mut out).unwrap();
    out[..n].to_vec()
}

pub const SECTOR: usize = 4096;

/// How an operation cut short leaves the flash.
#[derive(Clone, Copy, Debug)]
pub enum Tear {
    /// Nothing of the interrupted operation happened.
    None,
    /// Half of it happened (bytes, in order), the byte after half-programmed.
    Half,
    /// All but its last byte happened.
    AllButLast,
}

/// A NOR flash of four 4 KiB sectors (the two slots, the two key
/// sectors: [`LAYOUT`]) that programs by clearing bits and
/// erases to 0xFF, and loses power after `budget` operations: the
/// operation it loses power in is torn as `tear` says, and every later one
/// fails.
#[derive(Clone, Debug)]
pub struct SimFlash {
    pub mem: Vec<u8>,
    pub budget: Option<usize>,
    pub tear: Tear,
    pub operations: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PowerLost;

/// Counts an operation of `len` bytes against a power `budget` of
/// operations: `Some(n)` when the power goes after n of its bytes (torn as
/// `tear` says), an error for every operation after that.
pub fn power_step(
    budget: &mut Option<usize>,
    tear: Tear,
    operations: &mut usize,
    len: usize,
) -> Result<Option<usize>, PowerLost> {
    *operations += 1;
    match *budget {
        Some(0) => Err(PowerLost),
        Some(1) => {
            *budget = Some(0);
            Ok(Some(match tear {
                Tear::None => 0,
                Tear::Half => len / 2,
                Tear::AllButLast => len.saturating_sub(1),
            }))
        }
        Some(n) => {
            *budget = Some(n - 1);
            Ok(None)
        }
        None => Ok(None),
    }
}

/// `record(seed)` encoded and sealed with `sequence` by `pair` for [`fleet`].
pub fn signed_by(pair: &salty::Keypair, seed: u64, sequence: u32) -> Vec<u8> {
    use flocktune_firmware::deploy::trust::{seal, MAX_SIGNED_LEN};
    let blob = encoded(&record(seed));
    let id = PublicKey(pair.public.to_bytes()).id();
    let mut out = [0u8; MAX_SIGNED_LEN];
    let len = seal(&blob, sequence, id, fleet(), |m| pair.sign(m).to_bytes(), &mut out).unwrap();
    out[..len].to_vec()
}

impl NorFlashError for PowerLost {
    fn kind(&self) -> NorFlashErrorKind {
        NorFlashErrorKind::Other
    }
}

impl SimFlash {
    pub fn new() -> Self {
        Self { mem: vec![0xFF; 4 * SECTOR], budget: None, tear: Tear::None, operations: 0 }
    }

    /// Counts an operation; `Some(n)`: power is lost after n of its `len` bytes.
    fn step(&mut self, len: usize) -> Result<Option<usize>, PowerLost> {
        power_step(&mut self.budget, self.tear, &mut self.operations, len)
    }
}

impl ErrorType for SimFlash {
    type Error = PowerLost;
}

impl ReadNorFlash for SimFlash {
    const READ_SIZE: usize = 1;
    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), PowerLost> {
        let o = offset as usize;
        bytes.copy_from_slice(&self.mem[o..o + bytes.len()]);
        Ok(())
    }
    fn capacity(&self) -> usize {
        self.mem.len()
    }
}

impl NorFlash for SimFlash {
    const WRITE_SIZE: usize = 4;
    const ERASE_SIZE: usize = SECTOR;
    fn erase(&mut self, from: u32, to: u32) -> Result<(), PowerLost> {
        let (from, to) = (from as usize, to as usize);
        assert!(from % SECTOR == 0 && to % SECTOR == 0 && to <= self.mem.len());
        let cut = self.step(to - from)?;
        let done = cut.unwrap_or(to - from);
        self.mem[from..from + done].fill(0xFF);
        cut.map_or(Ok(()), |_| Err(PowerLost))
    }
    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), PowerLost> {
        let o = offset as usize;
        assert!(o % 4 == 0 && bytes.len() % 4 == 0);
        let cut = self.step(bytes.len())?;
        let done = cut.unwrap_or(bytes.len());
        for (m, b) in self.mem[o..o + done].iter_mut().zip(bytes) {
            *m &= b;
        }
        if let Some(n) = cut {
            if n < bytes.len() {
                // The byte being programmed when power went: its low half only.
                self.mem[o + n] &= bytes[n] | 0xF0;
            }
            return Err(PowerLost);
        }
        Ok(())
    }
}
