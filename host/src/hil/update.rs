//! Updates over a robot's link: the host's checks before it sends
//! anything ([`check_update`], which takes a key set too), then the signed blob
//! or key set in chunks, resumed from where the robot says it is after a
//! lost or reordered chunk, and the commit ([`push_update`]), whose answer
//! counts only if it names what was sent ([`Expected`]). The robot's side
//! is `flocktune_firmware::deploy::update`.

use super::link::{HilError, QemuLink};
use crate::image::{Image, ImageError};
use crate::limits::MAX_SEQUENCE_STEP;
use flocktune_firmware::deploy::slots::SlotId;
use flocktune_firmware::deploy::trust::{self, check_key_set, Opened, TrustedKeys, KEY_SET_MAGIC};
use flocktune_firmware::deploy::update::{self as update, MAX_UPDATE_LEN};
use flocktune_shared::update::{UpdateRefusal, UpdateReply, UpdateRequest, UPDATE_CHUNK};
use std::fmt;
use std::time::Duration;

/// Why an update was not installed.
#[derive(Debug)]
#[non_exhaustive]
pub enum UpdateError {
    /// The image would not run the blob (its keys, its signature), or has no keys.
    Image(ImageError),
    /// The image trusts no keys: it takes no updates over the link.
    NoKeys,
    /// The image cannot run the gains (their dimension, filter or
    /// barriers): the robot would install them and then run none.
    Unrunnable(Vec<crate::image::FlashRefusal>),
    /// The robot, running the gains and keys the image's slots hold, would
    /// refuse the update (its policy, another flock or robot, an older
    /// sequence number, a key set it may not take).
    WouldRefuse(UpdateRefusal),
    /// The sequence number jumps further above the robot's than
    /// [`MAX_SEQUENCE_STEP`]: `--force` sends it anyway.
    SequenceJump {
        /// The running gains' sequence number.
        running: u32,
        /// The update's.
        offered: u32,
    },
    /// The link failed.
    Link(HilError),
    /// The robot refused a step.
    Refused(UpdateRefusal),
    /// The robot answered something no step asks for.
    Unexpected(UpdateReply),
    /// The robot said it installed something other than what was sent.
    WrongInstall {
        /// What it was sent (and where it should go).
        expected: Expected,
        /// What it said.
        reply: UpdateReply,
    },
    /// The robot's progress stopped moving.
    Stalled {
        /// Bytes it holds.
        received: u16,
    },
}

impl fmt::Display for UpdateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Image(e) => e.fmt(f),
            Self::NoKeys => f.write_str(
                "the image trusts no keys, so it takes no updates over the link (provision keys with flash --trust)",
            ),
            Self::WouldRefuse(r @ UpdateRefusal::Rollback { .. }) => {
                write!(f, "the robot would refuse it: {r} (sign the gains with a higher --sequence)")
            }
            Self::WouldRefuse(r) => write!(f, "the robot would refuse it: {r}"),
            Self::Unrunnable(why) => {
                f.write_str("the robot's image cannot run these gains, which it would install and then run none of: ")?;
                crate::image::policy::write_refusals(f, why)
            }
            Self::SequenceJump { running, offered } => write!(
                f,
                "sequence {offered} jumps more than {MAX_SEQUENCE_STEP} above the robot's {running}: a robot \
                 updated to it refuses every later release numbered below it (--force sends it anyway)"
            ),
            Self::Link(e) => write!(f, "the robot's link: {e}"),
            Self::Refused(r) => write!(f, "the robot refused the update: {r}"),
            Self::Unexpected(r) => write!(f, "the robot answered {r:?}, which no step asks for"),
            Self::WrongInstall { expected, reply } => write!(
                f,
                "the robot answered {reply:?} to the commit of {expected}: not what was sent, so the update \
                 is not taken as installed"
            ),
            Self::Stalled { received } => write!(f, "the robot's progress stopped at {received} bytes"),
        }
    }
}

impl std::error::Error for UpdateError {}

/// What a robot must say it installed for an update to count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expected {
    /// Gains of this sequence number, into this slot.
    Gains {
        /// The slot the robot does not run.
        slot: SlotId,
        /// The blob's sequence number.
        sequence: u32,
    },
    /// A key set of this epoch, into this key sector.
    Keys {
        /// The key sector the robot does not use.
        sector: SlotId,
        /// The key set's epoch.
        epoch: u32,
    },
}

impl fmt::Display for Expected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Gains { slot, sequence } => {
                write!(f, "gains of sequence {sequence} into slot {}", slot.name())
            }
            Self::Keys { sector, epoch } => write!(f, "key set {epoch} into key sector {}", sector.name()),
        }
    }
}

impl Expected {
    /// Whether `reply` says the robot installed exactly this.
    pub fn matches(&self, reply: &UpdateReply) -> bool {
        match (*self, *reply) {
            (Self::Gains { slot, sequence }, UpdateReply::Installed { slot: s, sequence: n }) => {
                s == slot as u8 && n == sequence
            }
            (Self::Keys { sector, epoch }, UpdateReply::KeysInstalled { sector: s, epoch: e, .. }) => {
                s == sector as u8 && e == epoch
            }
            _ => false,
        }
    }
}

/// What the host checked before sending an update.
#[derive(Clone, Debug, PartialEq)]
pub struct Checked {
    /// The signed blob, opened with the image's keys (none for a key set).
    pub blob: Option<Opened>,
    /// The key set (none for a blob).
    pub keys: Option<TrustedKeys>,
    /// What the robot must say it installed.
    pub expected: Expected,
}

/// Checks, before anything is sent, that a robot booted from `image`
/// would take the update `bytes` (a signed blob or a signed key set), with
/// the robot's own checks: for a blob, the image trusts keys and one of
/// them signed it for its fleet (`trust::open`), and
/// `flocktune_firmware::deploy::update::check_update` under the image's
/// policy against the gains its slots hold (certified, the same flock,
/// parameters and robot, a higher sequence number, here no further than
/// [`MAX_SEQUENCE_STEP`] above it unless `force`), and gains it can run
/// (its dimension, filter and barriers, as `flash` refuses them:
/// [`crate::image::policy::unrunnable`]); for a key set,
/// `check_key_set` against its keys.
pub fn check_update(image: &Image, bytes: &[u8], force: bool) -> Result<Checked, UpdateError> {
    let Some((sector, keys)) = image.keys().map_err(UpdateError::Image)? else {
        return Err(UpdateError::NoKeys);
    };
    if bytes.starts_with(&KEY_SET_MAGIC) {
        let new =
            check_key_set(&keys, bytes).map_err(|r| UpdateError::WouldRefuse(UpdateRefusal::KeySet(r)))?;
        let expected = Expected::Keys { sector: sector.other(), epoch: new.epoch() };
        return Ok(Checked { blob: None, keys: Some(new), expected });
    }
    if !bytes.starts_with(&trust::SIGNED_MAGIC) {
        return Err(UpdateError::WouldRefuse(UpdateRefusal::NotSigned));
    }
    let opened = image.open(bytes).map_err(UpdateError::Image)?;
    // Gains the image cannot run, which it would install and then refuse at boot.
    let unrunnable = crate::image::policy::unrunnable(image, &opened.blob);
    if !unrunnable.is_empty() {
        return Err(UpdateError::Unrunnable(unrunnable));
    }
    let running = image.running().map_err(UpdateError::Image)?;
    let policy = keys.policy();
    // What the robot holds the update to, found in its flash as it finds it.
    let mut slots = image.slots().ok_or(UpdateError::NoKeys)?;
    let held = update::held_to(&mut slots, running.as_ref().map(|(s, o)| (*s, o)))
        .map_err(|_| UpdateError::Image(ImageError::Unreadable))?;
    update::check_update(&held, &opened, &policy).map_err(UpdateError::WouldRefuse)?;
    let offered = opened.signer.sequence().unwrap_or(0);
    let ran = held.floor.unwrap_or(0);
    if offered.saturating_sub(ran) > MAX_SEQUENCE_STEP && !force {
        return Err(UpdateError::SequenceJump { running: ran, offered });
    }
    Ok(Checked {
        blob: Some(opened),
        keys: None,
        expected: Expected::Gains { slot: held.slot, sequence: offered },
    })
}

/// How [`push_update`] talks to the robot.
#[derive(Clone, Copy, Debug)]
pub struct UpdateOptions {
    /// How long to wait for each answer.
    pub deadline: Duration,
    /// How often to send a step again after no answer or a damaged one.
    pub retries: u32,
    /// Continue the update the robot holds (from its progress) instead of
    /// beginning it again.
    pub resume: bool,
    /// Stop after this many chunks, without committing (for tests of an
    /// update cut short).
    pub stop_after_chunks: Option<usize>,
}

impl Default for UpdateOptions {
    fn default() -> Self {
        Self { deadline: Duration::from_secs(10), retries: 3, resume: false, stop_after_chunks: None }
    }
}

/// What an update did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pushed {
    /// The robot's answer to the commit, which names what was sent; `None`
    /// when stopped before the commit.
    pub installed: Option<UpdateReply>,
    /// Chunks sent.
    pub chunks: usize,
    /// Times the robot's progress sent the host back (a lost or reordered chunk).
    pub resumed: usize,
}

/// Sends `bytes` to the robot on `link` in chunks and commits it; the
/// commit counts only if the robot's answer is `expected`.
pub fn push_update(
    link: &mut QemuLink,
    bytes: &[u8],
    expected: Expected,
    options: UpdateOptions,
) -> Result<Pushed, UpdateError> {
    let len = match u16::try_from(bytes.len()) {
        Ok(n) if bytes.len() <= MAX_UPDATE_LEN => n,
        _ => return Err(UpdateError::Refused(UpdateRefusal::TooLong { max: MAX_UPDATE_LEN as u16 })),
    };
    let mut step = |request: &UpdateRequest| link.update_step(request, options.deadline, options.retries);
    let first = if options.resume { UpdateRequest::Status } else { UpdateRequest::Begin { len } };
    // Resumed, every chunk goes again from the start: the robot checks the
    // bytes it holds against them (a Conflict means it holds another
    // update of the same length, and the update begins again).
    let mut offset = match step(&first).map_err(UpdateError::Link)? {
        UpdateReply::Progress { len: begun, .. } if begun == len => 0,
        UpdateReply::Progress { .. } if options.resume => {
            // Nothing to resume (the robot restarted, or another update): begin.
            progress(step(&UpdateRequest::Begin { len }).map_err(UpdateError::Link)?)?
        }
        other => return Err(unexpected(other)),
    };
    let (mut chunks, mut resumed) = (0, 0);
    // Every chunk at most a few times over: a robot that keeps sending the
    // host back is not making progress.
    let budget = 4 * usize::from(len).div_ceil(UPDATE_CHUNK) + 4;
    while offset < len {
        if options.stop_after_chunks.is_some_and(|n| chunks >= n) {
            return Ok(Pushed { installed: None, chunks, resumed });
        }
        if chunks >= budget {
            return Err(UpdateError::Stalled { received: offset });
        }
        let start = usize::from(offset);
        let end = (start + UPDATE_CHUNK).min(bytes.len());
        // At most UPDATE_CHUNK bytes, so the push fits.
        let data = heapless::Vec::from_slice(&bytes[start..end]).unwrap_or_default();
        chunks += 1;
        match step(&UpdateRequest::Chunk { offset, data }).map_err(UpdateError::Link)? {
            UpdateReply::Progress { received, .. } => offset = received,
            UpdateReply::Refused(UpdateRefusal::OutOfOrder { expected }) => {
                offset = expected;
                resumed += 1;
            }
            UpdateReply::Refused(UpdateRefusal::Conflict { .. }) if options.resume => {
                offset = progress(step(&UpdateRequest::Begin { len }).map_err(UpdateError::Link)?)?;
                resumed += 1;
            }
            other => return Err(unexpected(other)),
        }
    }
    match step(&UpdateRequest::Commit).map_err(UpdateError::Link)? {
        reply if expected.matches(&reply) => Ok(Pushed { installed: Some(reply), chunks, resumed }),
        reply @ (UpdateReply::Installed { .. } | UpdateReply::KeysInstalled { .. }) => {
            Err(UpdateError::WrongInstall { expected, reply })
        }
        other => Err(unexpected(other)),
    }
}

/// What [`update_robot`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Updated {
    /// What the host checked before sending.
    pub checked: Checked,
    /// What the update took.
    pub pushed: Pushed,
    /// The image as the robot's flash is after the update.
    pub image: Image,
    /// The line the robot printed when booted again from that flash.
    pub boot_line: String,
}

/// Why [`update_robot`] did not report an update installed.
#[derive(Debug)]
#[non_exhaustive]
pub enum UpdateRobotError {
    /// The update was not sent, or not installed.
    Update(UpdateError),
    /// The robot's flash could not be saved, or the robot booted again.
    Link(HilError),
    /// The robot's flash, saved after the update, does not hold what was
    /// sent: it says it installed it, and would boot something else.
    NotInFlash {
        /// What was sent.
        expected: Expected,
        /// What the saved flash boots (its boot line).
        boots: String,
    },
    /// A file could not be written or read.
    Io(std::io::Error),
}

impl fmt::Display for UpdateRobotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Update(e) => e.fmt(f),
            Self::Link(e) => write!(f, "reading the robot back: {e}"),
            Self::NotInFlash { expected, boots } => write!(
                f,
                "the robot answered that it installed {expected}, but its flash read back boots otherwise: {boots}"
            ),
            Self::Io(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for UpdateRobotError {}

/// Sends the update `bytes` (a signed blob or a signed key set) to a
/// robot booted from `image_path` under QEMU, and reports it installed
/// only from the evidence: the host's checks first ([`check_update`]),
/// then the robot's answer naming what was sent ([`push_update`]), then
/// its flash saved (through QMP), read back, and booted again in a second
/// QEMU: the slot it was sent to must hold the bytes sent and its boot
/// line name their key and sequence (for a key set: the flash must hold
/// the new keys). `work` is a folder for the
/// machine's socket and files.
pub fn update_robot(
    image_path: &std::path::Path,
    bytes: &[u8],
    force: bool,
    work: &std::path::Path,
    options: UpdateOptions,
) -> Result<Updated, UpdateRobotError> {
    use flocktune_firmware::deploy::boot::BootLine;
    use flocktune_firmware::deploy::trust::Signer;
    let image = Image::read(image_path).map_err(|e| UpdateRobotError::Update(UpdateError::Image(e)))?;
    let checked = check_update(&image, bytes, force).map_err(UpdateRobotError::Update)?;
    let socket = work.join("monitor.sock");
    let mut link = QemuLink::spawn_with_monitor(image_path, Duration::from_secs(30), &socket)
        .map_err(UpdateRobotError::Link)?;
    link.boot().map_err(UpdateRobotError::Link)?;
    let pushed =
        push_update(&mut link, bytes, checked.expected, options).map_err(UpdateRobotError::Update)?;
    let (address, len) = image.sections().span();
    let dump = work.join("flash.bin");
    link.power_cut(address, len, &dump).map_err(UpdateRobotError::Link)?;
    let memory = std::fs::read(&dump).map_err(UpdateRobotError::Io)?;
    let (after, _) = image.with_flash_memory(address, &memory);
    let path = work.join("read-back.elf");
    std::fs::write(&path, after.bytes()).map_err(UpdateRobotError::Io)?;
    let rebooted = QemuLink::spawn(&path, Duration::from_secs(30)).map_err(UpdateRobotError::Link)?;
    let boot_line = rebooted.boot_line.clone();
    let booted = BootLine::parse(&boot_line);
    let holds = match (checked.expected, &checked.blob) {
        (Expected::Gains { sequence, slot }, Some(sent)) => {
            let key = match sent.signer {
                Signer::Verified { key, .. } => Some(key),
                _ => None,
            };
            // The slot sent to holds the very bytes sent, and the robot boots them.
            let sections = after.sections();
            let section = match (slot, sections.signed) {
                (SlotId::A, _) => Some(sections.slot_a),
                (SlotId::B, Some(signed)) => Some(signed.slot_b),
                (SlotId::B, None) => None,
            };
            let stored = section.is_some_and(|s| after.section(s).starts_with(bytes));
            stored
                && matches!(booted, Some(BootLine::GainsOk { signer: Signer::Verified { key: k, sequence: n }, .. })
                    if Some(k) == key && n == sequence)
        }
        (Expected::Keys { .. }, _) => after.keys().ok().flatten().map(|(_, k)| k) == checked.keys,
        _ => false,
    };
    if !holds {
        return Err(UpdateRobotError::NotInFlash { expected: checked.expected, boots: boot_line });
    }
    Ok(Updated { checked, pushed, image: after, boot_line })
}

fn progress(reply: UpdateReply) -> Result<u16, UpdateError> {
    match reply {
        UpdateReply::Progress { received, .. } => Ok(received),
        other => Err(unexpected(other)),
    }
}

fn unexpected(reply: UpdateReply) -> UpdateError {
    match reply {
        UpdateReply::Refused(r) => UpdateError::Refused(r),
        other => UpdateError::Unexpected(other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_answer_naming_what_was_sent_counts() {
        let gains = Expected::Gains { slot: SlotId::B, sequence: 2 };
        assert!(gains.matches(&UpdateReply::Installed { slot: 1, sequence: 2 }));
        for wrong in [
            UpdateReply::Installed { slot: 0, sequence: 2 },
            UpdateReply::Installed { slot: 1, sequence: 3 },
            UpdateReply::Installed { slot: 1, sequence: 1 },
            UpdateReply::KeysInstalled { sector: 1, epoch: 2, gains_kept: true },
            UpdateReply::Progress { received: 0, len: 0 },
        ] {
            assert!(!gains.matches(&wrong), "{wrong:?}");
        }
        let keys = Expected::Keys { sector: SlotId::B, epoch: 4 };
        assert!(keys.matches(&UpdateReply::KeysInstalled { sector: 1, epoch: 4, gains_kept: false }));
        assert!(!keys.matches(&UpdateReply::KeysInstalled { sector: 0, epoch: 4, gains_kept: false }));
        assert!(!keys.matches(&UpdateReply::KeysInstalled { sector: 1, epoch: 5, gains_kept: true }));
    }
}
