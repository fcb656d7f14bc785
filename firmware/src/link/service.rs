//! A robot's side of its link, whole: boot on the newest valid key set and
//! gain slot, then answer every frame: sense frames with control frames
//! (the [`Responder`]), update steps with their progress, a committed
//! update by installing it and running it (new gains) or trusting it (new
//! keys) from the next frame on.
//!
//! It fails closed: a robot built for signed gains whose key sectors are
//! erased or corrupt runs no gains (every sense frame is answered
//! `NoGains`) and says why at boot.

use embedded_storage::nor_flash::NorFlash;
use flocktune_shared::frame::{HostFrame, RobotFrame};
use flocktune_shared::update::{UpdateReply, UpdateRequest};

use crate::deploy::blob::BlobError;
use crate::deploy::boot::BootLine;
use crate::deploy::slots::{KeyBoot, SlotId, Slots, SlotsError};
use crate::deploy::trust::{Opened, TrustError, TrustedKeys};
use crate::deploy::update::{self, Committed, Receiver, Step, Trusted};
use crate::link::hil::Responder;
use crate::link::HostView;

/// A robot serving its link, with controllers of capacities `N`, `K`.
#[derive(Clone, Debug)]
pub struct Robot<F, const N: usize, const K: usize> {
    slots: Slots<F>,
    keys: Option<(SlotId, TrustedKeys)>,
    running: Option<(SlotId, Opened)>,
    /// Why the robot runs no gains, when it does not.
    refusal: Option<TrustError>,
    responder: Responder<N, K>,
    receiver: Receiver,
}

impl<F: NorFlash, const N: usize, const K: usize> Robot<F, N, K> {
    /// Boots on the newest valid key set in the key sectors (none, or a
    /// corrupt one: no gains run) and the newest valid slot checked
    /// against it ([`Robot::unbooted`], then [`Robot::boot_in_place`]).
    pub fn boot(slots: Slots<F>) -> Result<Self, SlotsError> {
        let mut robot = Self::unbooted(slots);
        robot.boot_in_place()?;
        Ok(robot)
    }

    /// A robot on `slots` that runs no gains and trusts no keys until it
    /// is booted ([`Robot::boot_in_place`]): what an image builds once, in
    /// the frame that then serves its link, and boots in place (a robot is
    /// kilobytes: [`Robot::boot`] moves it once more). Out of line, so
    /// that it is written straight into the caller's place: inlined, the
    /// image built it in a temporary and copied it (3.4 KiB more stack
    /// with the `sent-accelerations` feature).
    #[inline(never)]
    pub fn unbooted(slots: Slots<F>) -> Self {
        Self {
            slots,
            keys: None,
            running: None,
            refusal: Some(TrustError::NoKeys),
            responder: Responder::new(None, None),
            receiver: Receiver::new(),
        }
    }

    /// Reads the key sectors and the slots into `self`, and configures the
    /// responder for the gains found. Out of line: the key set and blobs
    /// it opens are on the stack only while it runs.
    #[inline(never)]
    pub fn boot_in_place(&mut self) -> Result<(), SlotsError> {
        match self.slots.boot_keys()? {
            KeyBoot::Corrupt(e) => self.refusal = Some(TrustError::KeyStore(e)),
            KeyBoot::Erased => self.refusal = Some(TrustError::NoKeys),
            KeyBoot::Keys(sector, keys) => {
                let boot = self.slots.boot(Some(&keys))?;
                // The reason to report: slot A's, unless A is merely erased.
                let erased =
                    |r: &Option<TrustError>| matches!(r, Some(TrustError::Blob(BlobError::BadMagic)));
                let reason = if erased(&boot.refused[0]) && boot.refused[1].is_some() {
                    boot.refused[1]
                } else {
                    boot.refused[0]
                };
                self.refusal = if boot.active.is_some() { None } else { reason };
                self.keys = Some((sector, keys));
                self.running = boot.active;
            }
        }
        self.responder.configure(self.running.as_ref().map(|(_, o)| &o.blob));
        Ok(())
    }

    /// The boot line for the gains the robot runs, or why it runs none
    /// (printed as [`crate::deploy::boot::NoGainsLine`]).
    pub fn boot_line(&self) -> Result<BootLine<'_>, TrustError> {
        match (&self.running, &self.keys) {
            (Some((_, opened)), Some((_, keys))) => {
                Ok(BootLine::running(&opened.blob, opened.signer, &keys.policy()))
            }
            _ => Err(self.refusal.unwrap_or(TrustError::Blob(BlobError::BadMagic))),
        }
    }

    /// The slot and blob the robot runs.
    pub fn running(&self) -> Option<&(SlotId, Opened)> {
        self.running.as_ref()
    }

    /// The keys the robot trusts and their key sector.
    pub fn keys(&self) -> Option<&(SlotId, TrustedKeys)> {
        self.keys.as_ref()
    }

    /// The answer to one frame. Never panics.
    pub fn handle(&mut self, frame: &HostFrame) -> RobotFrame {
        match frame {
            HostFrame::Sense(sense) => RobotFrame::Control(self.responder.respond(sense)),
            HostFrame::SenseSending(sense) => RobotFrame::Control(self.responder.respond(sense)),
            HostFrame::Update { id, request } => self.update_step(*id, request),
        }
    }

    /// The answer to a frame read in place ([`crate::link::decode_view`]):
    /// the same as [`Robot::handle`]'s to the frame decoded whole, in a few
    /// hundred bytes of stack instead of the frame's kilobytes. Never panics.
    pub fn handle_view(&mut self, view: &HostView<'_>) -> RobotFrame {
        match view {
            HostView::Sense(sense) => RobotFrame::Control(self.responder.respond_view(sense)),
            HostView::Update { id, request } => self.update_step(*id, request),
        }
    }

    /// The answer to update step `request` of id `id`.
    fn update_step(&mut self, id: u16, request: &UpdateRequest) -> RobotFrame {
        let (reply, committed) = match self.receiver.take(request) {
            Step::Reply(reply) => (reply, false),
            Step::Commit(bytes) => {
                let signer = self.running.as_ref().and_then(|(_, o)| match o.signer {
                    crate::deploy::trust::Signer::Verified { key, .. } => Some(key),
                    _ => None,
                });
                let trusted = Trusted { keys: &mut self.keys, running: &mut self.running };
                let reply = match update::commit(bytes, trusted, &mut self.slots) {
                    Ok(Committed::Gains(slot, sequence)) => {
                        UpdateReply::Installed { slot: slot as u8, sequence }
                    }
                    Ok(Committed::Keys(sector, gains_kept)) => {
                        let epoch = self.keys.as_ref().map_or(0, |(_, k)| k.epoch());
                        if !gains_kept {
                            // Every slot's key was left out: revoked.
                            self.refusal = signer.map(TrustError::UntrustedKey).or(self.refusal);
                        }
                        UpdateReply::KeysInstalled { sector: sector as u8, epoch, gains_kept }
                    }
                    Err(refusal) => UpdateReply::Refused(refusal),
                };
                self.responder.configure(self.running.as_ref().map(|(_, o)| &o.blob));
                (reply, true)
            }
        };
        // A commit sent again (its answer lost) gets the same answer.
        if committed {
            self.receiver.committed(reply);
        }
        RobotFrame::Update { id, reply }
    }

    /// The answer to bytes that were not a valid frame.
    pub fn bad_frame() -> RobotFrame {
        RobotFrame::Control(Responder::<N, K>::bad_frame())
    }

    /// The slots back (to look at the flash after a run).
    pub fn into_slots(self) -> Slots<F> {
        self.slots
    }
}
