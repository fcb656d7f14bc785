//! Firmware images: the gain slots and trusted keys of an ELF built from
//! `firmware/image`, and gains and keys written into them.
//!
//! - [`elf`]: the image file read once and checked ([`Image`]): its
//!   deployment sections, bounded by the file and a 64 KiB span, and the
//!   markers of what it runs (its certificate policy, the safety filter,
//!   one dimension);
//! - [`memory`]: the sections as the robot's flash: the keys it trusts and
//!   the gains it runs, found as it finds them at boot;
//! - [`policy`]: what the host lets through beyond the robot's own
//!   certificate policy (the robot model, what the image runs, rollbacks).
//!
//! [`flash`] is `flocktune flash`'s whole check and write: it provisions
//! the keys it is given (a key set for a fleet, with the image's policy),
//! checks the blob exactly as the image will at boot
//! (`flocktune_firmware::deploy::trust::open`: an image built with signed
//! updates runs only blobs signed by one of its keys for its fleet, and
//! none without keys), holds it to the [`FlashPolicy`], writes it at the
//! start of slot A and erases slot B; nothing else in the image changes.

pub mod elf;
pub mod memory;
pub mod policy;

pub use elf::{
    Image, Section, Sections, SignedSections, KEYS_B_SECTION, KEYS_SECTION, SECTOR, SLOT_B_SECTION,
    SLOT_SECTION,
};
pub use memory::MemoryFlash;
pub use policy::{refusals, FlashPolicy, FlashRefusal, RobotField};

use crate::files::ReadError;
use flocktune_firmware::deploy::blob::{BlobError, VerificationState};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::trust::{
    self, FleetId, KeyStoreError, Opened, PublicKey, Signer, TrustError, TrustedKeys, SIGNED_MAGIC,
};
use flocktune_shared::robot::ValidRobot;
use std::fmt;

/// Why an image could not be read or written.
#[derive(Debug)]
#[non_exhaustive]
pub enum ImageError {
    /// A file could not be read.
    Read(ReadError),
    /// The image is not an ELF file.
    NotElf,
    /// The image has no gain slot: not a flocktune firmware image.
    NoSlot,
    /// A deployment section is not one whole sector, sector-aligned, with
    /// its bytes in the file.
    BadSection(&'static str),
    /// Some, not all, of slot B and the two key sectors.
    PartialSections,
    /// Two deployment sections overlap, in memory or in the file.
    OverlappingSections,
    /// The deployment sections lie further apart than a robot's flash is read.
    SectionsTooFarApart,
    /// The image carries no certificate policy marker: built by an older
    /// flocktune, it reads neither this format of blobs nor of key stores.
    NoPolicyMark,
    /// The deployment memory could not be read as a robot's flash.
    Unreadable,
    /// The image's board marker names a board this flocktune does not know
    /// (its number), or is cut short.
    UnknownBoard(Option<u8>),
    /// A deployment section is not where the image's board keeps it: the
    /// robot would not read the bytes written there as its slot.
    OffBoard {
        /// The section.
        section: &'static str,
        /// The image's board.
        board: flocktune_firmware::deploy::board::Board,
        /// Where the image has it.
        address: u64,
        /// Whether the image carries a board marker (without one it is
        /// taken for an mps2-an386 image).
        marked: bool,
    },
    /// The image carries two board markers.
    BoardMarkedTwice,
    /// No load segment of the image puts a deployment section's bytes at
    /// its address: what the robot's programmer writes there is something
    /// else.
    NotLoaded(&'static str),
    /// Another section of the image lies in a flash sector that holds a
    /// deployment section: the robot erases that sector whole when it
    /// writes the deployment section, and the other section with it.
    SharesSector {
        /// The other section's name (at most 64 bytes of it).
        section: String,
        /// The deployment section whose sector it lies in.
        deployment: &'static str,
        /// The sector's start.
        sector: u64,
    },
    /// The gains file is not a valid blob.
    Blob(BlobError),
    /// The image, with the keys it would trust, would not run the blob
    /// (unsigned, signed by another key or for another fleet, a bad
    /// signature, no keys at all).
    Untrusted(TrustError),
    /// The image's key sector holds a corrupt key store.
    KeyStore(KeyStoreError),
    /// Keys to provision, and the image has no key sectors (built without
    /// signed updates).
    NoKeySector,
    /// A signed blob for an image without key sectors, which cannot read one.
    SignedBlobNotReadable,
    /// The keys to provision do not make a key set.
    Provision(KeyStoreError),
    /// A policy to provision into an image without keys: its policy is built in.
    PolicyBuiltIn,
    /// The policy refuses the blob (every reason, at least one).
    Refused(Vec<FlashRefusal>),
    /// The image does not read the blob's format version, or the one its
    /// contents need (built without older versions' readers, or before
    /// the version).
    VersionNotRead {
        /// The blob's format version.
        version: u16,
        /// The oldest and newest versions the image reads.
        reads: (u16, u16),
    },
}

/// Where `board` keeps the deployment section `name`, as text.
fn board_section_address(board: flocktune_firmware::deploy::board::Board, name: &str) -> String {
    use flocktune_firmware::deploy::board::DEPLOYMENT_LAYOUT as L;
    let offset = match name {
        elf::SLOT_SECTION => L.gains[0],
        elf::SLOT_B_SECTION => L.gains[1],
        elf::KEYS_SECTION => L.keys[0],
        _ => L.keys[1],
    };
    board.section_address(offset).map_or_else(|| "no address".to_owned(), |a| format!("{a:#x}"))
}

impl ImageError {
    /// The messages of an image whose board or memory map is wrong.
    fn fmt_board(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnknownBoard(Some(n)) => {
                write!(
                    f,
                    "the image's board marker names board number {n}, which this flocktune does not know \
                     (an image for a newer flocktune's board, or a damaged marker)"
                )
            }
            Self::UnknownBoard(None) => f.write_str("the image's board marker is cut short"),
            Self::BoardMarkedTwice => {
                f.write_str("the image carries two board markers, so its board is not known")
            }
            Self::NotLoaded(name) => write!(
                f,
                "no load segment of the image puts its {name} section's bytes at the section's address: a \
                 programmer writing the image would put other bytes where the robot reads {name}"
            ),
            Self::SharesSector { section, deployment, sector } => write!(
                f,
                "the image's {section} section lies in the flash sector at {sector:#x} that holds its \
                 {deployment} section, which the robot erases whole to write {deployment}: an update \
                 would erase {section} too"
            ),
            Self::OffBoard { section, board, address, marked } => {
                let wanted = board_section_address(*board, section);
                if !marked {
                    f.write_str(
                        "the image carries no board marker, so it is taken for an mps2-an386 image: ",
                    )?;
                }
                write!(
                    f,
                    "the image's {section} section is at {address:#x}, where the {} board's memory map has no \
                     such section (it keeps it at {wanted}): its slots would not be where the robot reads them",
                    board.name()
                )
            }
            _ => Ok(()),
        }
    }
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => e.fmt(f),
            Self::NotElf => f.write_str("not an ELF file, so not a flocktune firmware image"),
            Self::NoSlot => {
                write!(f, "the image has no {SLOT_SECTION} section: not a flocktune firmware image")
            }
            Self::BadSection(name) => write!(
                f,
                "the image's {name} section is not one whole {SECTOR}-byte flash sector with its bytes in the file"
            ),
            Self::PartialSections => write!(
                f,
                "the image has some but not all of {SLOT_B_SECTION}, {KEYS_SECTION} and {KEYS_B_SECTION}"
            ),
            Self::OverlappingSections => f.write_str("the image's gain slots and key sectors overlap"),
            Self::SectionsTooFarApart => write!(
                f,
                "the image's gain slots and key sectors lie more than {} bytes apart",
                elf::MAX_DEPLOYMENT_SPAN
            ),
            Self::NoPolicyMark => f.write_str(
                "the image carries no certificate policy: it was built by an older flocktune and reads \
                 neither the blobs nor the key stores this one writes; build it again from firmware/image",
            ),
            Self::Unreadable => f.write_str("the image's gain slots and key sectors cannot be read"),
            Self::UnknownBoard(_)
            | Self::BoardMarkedTwice
            | Self::NotLoaded(_)
            | Self::SharesSector { .. }
            | Self::OffBoard { .. } => self.fmt_board(f),
            Self::Blob(e) => write!(f, "not a valid gain blob: {e}"),
            Self::Untrusted(e) => write!(f, "the image would not run these gains: {e}"),
            Self::KeyStore(e) => write!(f, "the image's key sectors: {e}"),
            Self::NoKeySector => f.write_str(
                "the image has no key sectors, so it cannot be given keys (built without signed updates)",
            ),
            Self::SignedBlobNotReadable => f.write_str(
                "a signed blob, and the image has no key sectors: an image built without signed \
                 updates runs plain gain blobs only",
            ),
            Self::Provision(e) => write!(f, "the keys to provision: {e}"),
            Self::PolicyBuiltIn => f.write_str(
                "the image's certificate policy is built in (it has no keys to provision it with): \
                 build it with FLOCKTUNE_MIN_TRIALS to change it",
            ),
            Self::Refused(refusals) => {
                f.write_str("refusing to flash ")?;
                policy::write_refusals(f, refusals)?;
                let mut flags: Vec<&str> = refusals.iter().filter_map(FlashRefusal::override_flag).collect();
                flags.dedup();
                if refusals.iter().all(|r| r.override_flag().is_some()) {
                    write!(f, " ({} flashes it anyway)", flags.join(" and "))?;
                }
                Ok(())
            }
            Self::VersionNotRead { version, reads: (oldest, newest) } => {
                write!(
                    f,
                    "the image reads gain blob format versions {oldest} to {newest}, and the blob is version {version}: "
                )?;
                if version < oldest {
                    f.write_str(
                        "build the image with the `legacy-blobs` feature, or certify the gains again into a current blob \
                         (`flocktune verify --certify BLOB -o NEW`, then sign that)",
                    )
                } else {
                    f.write_str("build the image again from firmware/image")
                }
            }
        }
    }
}

impl std::error::Error for ImageError {}

/// The keys to provision an image with, as `flash --trust` gives them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Provision {
    /// The public keys (1 to 4).
    pub keys: Vec<PublicKey>,
    /// The fleet the image's robot belongs to.
    pub fleet: FleetId,
    /// How many of the keys must sign a key set that replaces them.
    pub threshold: u8,
    /// The fewest trials a certificate may rest on (none: the image's built-in policy's).
    pub min_trials: Option<u32>,
}

impl Provision {
    /// The key store of `provision` at `epoch`, its policy the
    /// provision's fewest trials or else `default_policy`: the keys
    /// checked as a robot reads them, and the bytes of the key sector
    /// (what `flash --trust` writes into an image, `keystore` into a file).
    pub fn key_store(
        &self,
        epoch: u32,
        default_policy: GainPolicy,
    ) -> Result<(TrustedKeys, Vec<u8>), KeyStoreError> {
        let policy = match self.min_trials {
            None => default_policy,
            Some(n) => GainPolicy::new(n).ok_or(KeyStoreError::MinTrials)?,
        };
        let keys = TrustedKeys::new(&self.keys, self.fleet, epoch, self.threshold, policy)?;
        let mut store = [0u8; trust::MAX_KEY_STORE_LEN];
        let len = keys.write(&mut store)?;
        Ok((keys, store[..len].to_vec()))
    }
}

impl Image {
    /// The image with `provision`'s keys in key sector A (erased after
    /// them) and key sector B erased; the key set's epoch is one above the
    /// one the image trusted (1 for a fresh image).
    pub fn with_keys(mut self, provision: &Provision) -> Result<Self, ImageError> {
        let signed = self.sections().signed.ok_or(ImageError::NoKeySector)?;
        let epoch = self.keys().ok().flatten().map_or(1, |(_, k)| k.epoch().saturating_add(1));
        let (_, store) = provision.key_store(epoch, self.built_in_policy()).map_err(ImageError::Provision)?;
        self.write_section(signed.keys_a, &store);
        self.write_section(signed.keys_b, &[]);
        Ok(self)
    }

    /// Checks `blob` as the image will at boot: an image with signed
    /// updates runs only a blob signed by one of its keys for its fleet
    /// (none without keys); one without runs a plain blob; and only of a
    /// format version it reads.
    pub fn open(&self, blob: &[u8]) -> Result<Opened, ImageError> {
        let keys = if self.has_signed_updates() {
            Some(self.keys()?.ok_or(ImageError::Untrusted(TrustError::NoKeys))?.1)
        } else if blob.starts_with(&SIGNED_MAGIC) {
            return Err(ImageError::SignedBlobNotReadable);
        } else {
            None
        };
        let opened = trust::open(blob, keys.as_ref()).map_err(|e| match e {
            TrustError::Blob(e) => ImageError::Blob(e),
            e => ImageError::Untrusted(e),
        })?;
        // A version-6 blob naming the braking check, as written before
        // version 7, needs what version 7 needs.
        use flocktune_firmware::deploy::blob::{written_version, RECORD_VERSION};
        let version = match written_version(opened.blob.record()) {
            RECORD_VERSION => opened.blob.version(),
            needed => opened.blob.version().max(needed),
        };
        let reads = self.reads_blob_versions();
        if !(reads.0..=reads.1).contains(&version) {
            return Err(ImageError::VersionNotRead { version, reads });
        }
        Ok(opened)
    }

    /// The image with `blob` in slot A, erased after it, and slot B erased
    /// (so that no blob an update left there outranks it), if the image
    /// would run it ([`Image::open`]); the blob is not held to a
    /// [`FlashPolicy`] (`flocktune hil` runs its own, unverified gains).
    pub fn with_blob(mut self, blob: &[u8]) -> Result<(Self, Opened), ImageError> {
        let opened = self.open(blob)?;
        if let Some(signed) = self.sections().signed {
            self.write_section(signed.slot_b, &[]);
        }
        self.write_section(self.sections().slot_a, blob);
        Ok((self, opened))
    }
}

/// What [`flash`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Flashed {
    /// The image, with the gains (and keys) in it.
    pub image: Image,
    /// Length of the blob.
    pub blob_len: usize,
    /// Where it went.
    pub slot: Section,
    /// The refusals the policy overrode (empty under the strict policy).
    pub overridden: Vec<FlashRefusal>,
    /// The verification the image will report at boot, under its policy.
    pub verification: VerificationState,
    /// The image's certificate policy.
    pub policy: GainPolicy,
    /// Who signed the blob, as the image will report it at boot.
    pub signer: Signer,
    /// The keys the written image trusts (none: it runs plain gains).
    pub keys: Option<TrustedKeys>,
    /// The certificate, if the blob carries one.
    pub certificate: Option<flocktune_shared::Certificate>,
}

/// `blob` flashed into `image` for `robot` under `policy`: `provision`'s
/// keys first, if given (replacing the keys the image trusted), then the
/// blob checked as the image will check it at boot, held to the policy
/// (the image's certificate policy, the robot, what the image runs, no
/// rollback of the gains it ran), and written into slot A.
pub fn flash(
    image: Image,
    blob: &[u8],
    robot: ValidRobot,
    policy: FlashPolicy,
    provision: Option<&Provision>,
) -> Result<Flashed, ImageError> {
    let ran = image.running()?.and_then(|(_, o)| o.signer.sequence());
    let image = match provision {
        Some(p) => image.with_keys(p)?,
        None => image,
    };
    let opened = image.open(blob)?;
    let overridden = policy.apply(&image, &opened.blob, opened.signer.sequence(), robot, ran)?;
    let image_policy = image.policy()?;
    let verification = VerificationState::of(&image_policy.judge(&opened.blob));
    let keys = image.keys()?.map(|(_, k)| k);
    let slot = image.sections().slot_a;
    let (image, opened) = image.with_blob(blob)?;
    Ok(Flashed {
        image,
        blob_len: blob.len(),
        slot,
        overridden,
        verification,
        policy: image_policy,
        signer: opened.signer,
        keys,
        certificate: opened.blob.record().certificate.clone(),
    })
}
