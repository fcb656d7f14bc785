//! Updates over the link, the robot's side: reassembling a signed blob or
//! signed key set from its chunks ([`Receiver`]), deciding whether a blob
//! may replace the running gains ([`check_update`]), and installing it
//! into the inactive slot, or the key set into the inactive key sector
//! ([`commit`]). Message format: `flocktune_shared::update`.

use embedded_storage::nor_flash::NorFlash;
use flocktune_shared::update::{Mismatch, UpdateRefusal, UpdateReply, UpdateRequest};

use crate::deploy::blob::BlobError;
use crate::deploy::policy::GainPolicy;
use crate::deploy::slots::{SlotId, Slots};
use crate::deploy::trust::{
    self, check_key_set, Opened, TrustError, TrustedKeys, KEY_SET_MAGIC, MAX_SIGNED_KEY_SET_LEN,
    MAX_SIGNED_LEN,
};

/// The longest update: a signed blob or a signed key set.
pub const MAX_UPDATE_LEN: usize =
    if MAX_SIGNED_LEN > MAX_SIGNED_KEY_SET_LEN { MAX_SIGNED_LEN } else { MAX_SIGNED_KEY_SET_LEN };
// The longest update's length fits the u16 fields of the messages.
const _: () = assert!(MAX_UPDATE_LEN <= u16::MAX as usize);
/// The longest update, as the messages state lengths.
const MAX_LEN: u16 = MAX_UPDATE_LEN as u16;

/// Collects an update's chunks in order, in a buffer as long as the
/// longest update; `const fn new` so it can live in a `static`.
#[derive(Clone, Debug)]
pub struct Receiver {
    buf: [u8; MAX_UPDATE_LEN],
    received: u16,
    /// The length begun; `None`: no update in progress.
    len: Option<u16>,
    /// The answer to the update's commit, once it was committed: a commit
    /// sent again gets it again (nothing is installed twice).
    committed: Option<UpdateReply>,
}

/// What a [`Receiver`] makes of a request.
#[derive(Debug, PartialEq, Eq)]
pub enum Step<'a> {
    /// Answer with this.
    Reply(UpdateReply),
    /// A commit of a complete update: check and install these bytes.
    Commit(&'a [u8]),
}

impl Default for Receiver {
    fn default() -> Self {
        Self::new()
    }
}

impl Receiver {
    /// No update in progress.
    pub const fn new() -> Self {
        Self { buf: [0; MAX_UPDATE_LEN], received: 0, len: None, committed: None }
    }

    /// Records the answer to the update's commit (for a commit sent again).
    pub fn committed(&mut self, reply: UpdateReply) {
        if self.len.is_some() {
            self.committed = Some(reply);
        }
    }

    fn progress(&self) -> UpdateReply {
        UpdateReply::Progress { received: self.received, len: self.len.unwrap_or(0) }
    }

    /// Drops the update in progress, if any.
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// Takes one request. Never panics.
    pub fn take(&mut self, request: &UpdateRequest) -> Step<'_> {
        let refuse = |r| Step::Reply(UpdateReply::Refused(r));
        match request {
            UpdateRequest::Begin { len } => {
                if *len > MAX_LEN {
                    self.reset();
                    return refuse(UpdateRefusal::TooLong { max: MAX_LEN });
                }
                *self = Self { len: Some(*len), ..Self::new() };
                Step::Reply(self.progress())
            }
            UpdateRequest::Status => Step::Reply(self.progress()),
            UpdateRequest::Chunk { offset, data } => {
                let Some(len) = self.len else { return refuse(UpdateRefusal::NotBegun) };
                let (start, end) = (usize::from(*offset), usize::from(*offset) + data.len());
                if end > usize::from(len) {
                    return refuse(UpdateRefusal::TooLong { max: len });
                }
                let held = usize::from(self.received);
                if start > held {
                    return refuse(UpdateRefusal::OutOfOrder { expected: self.received });
                }
                // Bytes already held must be the same (a resent chunk);
                // the rest extends the update.
                let overlap = end.min(held);
                if let Some(i) = (start..overlap).find(|&i| self.buf[i] != data[i - start]) {
                    // i < MAX_SIGNED_LEN, which fits a u16.
                    return refuse(UpdateRefusal::Conflict { at: i as u16 });
                }
                if end > held {
                    self.buf[held..end].copy_from_slice(&data[held - start..]);
                    // end <= len, a u16.
                    self.received = end as u16;
                }
                Step::Reply(self.progress())
            }
            UpdateRequest::Commit => match (self.committed, self.len) {
                (Some(answer), _) => Step::Reply(answer),
                (None, None) => refuse(UpdateRefusal::NotBegun),
                (None, Some(len)) if self.received < len => {
                    refuse(UpdateRefusal::Incomplete { received: self.received, len })
                }
                (None, Some(len)) => Step::Commit(&self.buf[..usize::from(len)]),
            },
        }
    }
}

/// The refusal a failed signature check becomes on the link.
pub const fn refusal(e: TrustError) -> UpdateRefusal {
    match e {
        TrustError::KeyStore(_) => UpdateRefusal::NoKeys,
        TrustError::Envelope(_) | TrustError::Unsigned { .. } => UpdateRefusal::NotSigned,
        TrustError::UntrustedKey(_) => UpdateRefusal::UntrustedKey,
        TrustError::MissingSignature(_)
        | TrustError::NonCanonicalSignature(_)
        | TrustError::BadSignature(_) => UpdateRefusal::BadSignature,
        TrustError::Blob(BlobError::UnsupportedVersion(version)) => {
            UpdateRefusal::UnsupportedVersion { version }
        }
        TrustError::Blob(_) => UpdateRefusal::InvalidBlob,
        TrustError::OtherFleet { .. } => UpdateRefusal::OtherFleet,
        TrustError::NoKeys => UpdateRefusal::NoKeys,
        // TrustError is non_exhaustive; anything new refuses.
        #[allow(unreachable_patterns)]
        _ => UpdateRefusal::InvalidBlob,
    }
}

/// What an offered blob is held to besides the certificate policy, from
/// the robot's flash: the gains it is compared with for its flock and
/// robot (the running ones, else the newest installed in either slot,
/// signer revoked or not), the highest sequence number it must exceed (of
/// the running gains and of the newest installed), and the slot it goes
/// into (the one those gains are not in, so they survive a power cut).
#[derive(Clone, Debug, PartialEq)]
pub struct HeldTo {
    /// The gains the offered blob must match in flock and robot.
    pub reference: Option<Opened>,
    /// The sequence number it must exceed.
    pub floor: Option<u32>,
    /// The slot it is installed into.
    pub slot: SlotId,
}

/// What an update of a robot running `running` (from its flash `slots`)
/// is held to. After a key set revoked the running gains' signer the
/// robot runs none, but the gains it last installed still bound what it
/// takes: no rollback below them, no other flock or robot.
pub fn held_to<F: NorFlash>(
    slots: &mut Slots<F>,
    running: Option<(SlotId, &Opened)>,
) -> Result<HeldTo, crate::deploy::slots::SlotsError> {
    let installed = slots.newest_installed()?;
    let floor = running
        .and_then(|(_, o)| o.signer.sequence())
        .max(installed.as_ref().and_then(|(_, o)| o.signer.sequence()));
    let (slot, reference) = match (running, installed) {
        (Some((s, o)), _) => (s.other(), Some(o.clone())),
        (None, Some((s, o))) => (s.other(), Some(o)),
        (None, None) => (SlotId::A, None),
    };
    Ok(HeldTo { reference, floor, slot })
}

/// Whether `offered` (a blob whose signature a trusted key verified) may
/// replace the robot's gains ([`held_to`]): certified under `policy`
/// (`deploy::policy`), for the flock (size, dimension, flocking
/// parameters) and robot model of the reference gains, and with a
/// sequence number above the floor. A robot that never held gains takes
/// any certified blob.
pub fn check_update(held: &HeldTo, offered: &Opened, policy: &GainPolicy) -> Result<(), UpdateRefusal> {
    policy.judge(&offered.blob).map_err(UpdateRefusal::NotCertified)?;
    if let Some(reference) = &held.reference {
        let (r, o) = (reference.blob.record(), offered.blob.record());
        let mismatch = if r.agents != o.agents {
            Some(Mismatch::Agents)
        } else if r.dimension != o.dimension {
            Some(Mismatch::Dimension)
        } else if r.params != o.params {
            Some(Mismatch::Params)
        } else if r.robot != o.robot {
            Some(Mismatch::Robot)
        } else {
            None
        };
        if let Some(m) = mismatch {
            return Err(UpdateRefusal::Incompatible(m));
        }
    }
    let offered_sequence = offered.signer.sequence().unwrap_or(0);
    match held.floor {
        Some(s) if offered_sequence <= s => {
            Err(UpdateRefusal::Rollback { running: s, offered: offered_sequence })
        }
        _ => Ok(()),
    }
}

/// What a committed update changed.
#[derive(Clone, Debug, PartialEq)]
pub enum Committed {
    /// New gains, installed into this slot, with this sequence number.
    Gains(SlotId, u32),
    /// New keys, installed into this key sector; whether the robot runs
    /// gains under them (the newest slot they verify).
    Keys(SlotId, bool),
}

/// The robot's keys and gains, as [`commit`] reads and changes them.
#[derive(Debug)]
pub struct Trusted<'a> {
    /// The keys it trusts and their key sector (none: it takes no updates).
    pub keys: &'a mut Option<(SlotId, TrustedKeys)>,
    /// The gains it runs and their slot.
    pub running: &'a mut Option<(SlotId, Opened)>,
}

/// Checks `bytes` (a complete update) and installs it.
///
/// A signed blob: its signature with the robot's keys (an image without
/// keys takes no updates), [`check_update`] under their policy against
/// what the robot's gains hold it to ([`held_to`]), then
/// [`Slots::install`] into the slot those gains are not in, which reads
/// it back and checks it again; on success the new blob runs.
///
/// A signed key set: [`check_key_set`] against the keys, then
/// [`Slots::install_keys`] into the key sector not in use; on success the
/// robot trusts the new keys and runs what a reboot under them would (the
/// newest slot they verify: gains whose signer the set leaves out no
/// longer run).
///
/// Not inlined: its buffers would otherwise sit in the frame of every
/// sense frame the robot answers, below which the control law runs. Each
/// kind of update is checked and installed out of line too, so that the
/// robot's stack holds one kind's blobs at a time.
#[inline(never)]
pub fn commit<F: NorFlash>(
    bytes: &[u8],
    trusted: Trusted<'_>,
    slots: &mut Slots<F>,
) -> Result<Committed, UpdateRefusal> {
    if trusted.keys.is_none() {
        return Err(UpdateRefusal::NoKeys);
    }
    if bytes.starts_with(&KEY_SET_MAGIC) {
        return commit_keys(bytes, trusted, slots);
    }
    if !bytes.starts_with(&trust::SIGNED_MAGIC) {
        return Err(UpdateRefusal::NotSigned);
    }
    commit_gains(bytes, trusted, slots)
}

/// [`commit`] of a signed key set.
#[inline(never)]
fn commit_keys<F: NorFlash>(
    bytes: &[u8],
    trusted: Trusted<'_>,
    slots: &mut Slots<F>,
) -> Result<Committed, UpdateRefusal> {
    let Some((sector, keys)) = trusted.keys.as_ref() else { return Err(UpdateRefusal::NoKeys) };
    let new = check_key_set(keys, bytes).map_err(UpdateRefusal::KeySet)?;
    let other = sector.other();
    slots.install_keys(other, &new).map_err(|_| UpdateRefusal::Flash)?;
    // From now on the robot runs what a reboot under the new keys
    // would: the newest slot they verify, none if they verify neither.
    *trusted.running = slots.boot(Some(&new)).map_err(|_| UpdateRefusal::Flash)?.active;
    let kept = trusted.running.is_some();
    *trusted.keys = Some((other, new));
    Ok(Committed::Keys(other, kept))
}

/// [`commit`] of a signed gain blob.
#[inline(never)]
fn commit_gains<F: NorFlash>(
    bytes: &[u8],
    trusted: Trusted<'_>,
    slots: &mut Slots<F>,
) -> Result<Committed, UpdateRefusal> {
    let Some((_, keys)) = trusted.keys.as_ref() else { return Err(UpdateRefusal::NoKeys) };
    let slot = checked_offer(bytes, keys, trusted.running.as_ref(), slots)?;
    let installed = slots.install(slot, bytes, Some(keys)).map_err(|_| UpdateRefusal::Flash)?;
    let sequence = installed.signer.sequence().unwrap_or(0);
    *trusted.running = Some((slot, installed));
    Ok(Committed::Gains(slot, sequence))
}

/// The slot a signed gain blob `bytes` goes to, once its signature is
/// checked with `keys` and [`check_update`] finds it may replace what the
/// robot's gains hold it to (out of line: the offered and the held blobs
/// are on the stack only while it runs, not while it is installed).
#[inline(never)]
fn checked_offer<F: NorFlash>(
    bytes: &[u8],
    keys: &TrustedKeys,
    running: Option<&(SlotId, Opened)>,
    slots: &mut Slots<F>,
) -> Result<SlotId, UpdateRefusal> {
    let offered = trust::open(bytes, Some(keys)).map_err(refusal)?;
    let held = held_to(slots, running.map(|(s, o)| (*s, o))).map_err(|_| UpdateRefusal::Flash)?;
    check_update(&held, &offered, &keys.policy())?;
    // Gains this build cannot run would only stop the robot.
    if crate::deploy::build::unrunnable(&offered.blob).is_some() {
        return Err(UpdateRefusal::Unrunnable);
    }
    Ok(held.slot)
}
