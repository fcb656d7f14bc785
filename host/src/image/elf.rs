//! A firmware image file, read once and checked: its gain slots and key
//! sectors (where they are in memory and in the file), and the markers
//! that say what it runs.
//!
//! Every address and length read from the ELF is bounded before anything
//! is allocated: each deployment section must be one whole 4 KiB flash
//! sector, at a sector-aligned address, with its bytes inside the file,
//! the sections apart from one another and all within
//! [`MAX_DEPLOYMENT_SPAN`] bytes of each other (the largest memory a
//! robot's flash is ever read into).

use super::ImageError;
use crate::files::read_bounded;
use crate::limits::MAX_IMAGE_BYTES;
use flocktune_firmware::deploy::board::{Board, BOARD_MARK, BOARD_MARK_LEN, DEPLOYMENT_LAYOUT};
use flocktune_firmware::deploy::boot::{
    BLOB_VERSIONS_MARK, BLOB_VERSIONS_MARK_LEN, PLANAR_ONLY_MARK, POLICY_MARK, POLICY_MARK_LEN,
    SAFETY_FILTER_MARK, SENT_ACCELERATIONS_MARK, SPATIAL_ONLY_MARK,
};
use flocktune_firmware::deploy::policy::GainPolicy;
use object::{Object, ObjectSection};
use std::path::Path;

/// Name of the image's gain slot A (the one `flocktune flash` writes).
pub const SLOT_SECTION: &str = ".gain_slot";
/// Name of the image's gain slot B, which updates write.
pub const SLOT_B_SECTION: &str = ".gain_slot_b";
/// Name of the image's key sector A (the one `flocktune flash --trust` writes).
pub const KEYS_SECTION: &str = ".trusted_keys";
/// Name of the image's key sector B, which key rotations write.
pub const KEYS_B_SECTION: &str = ".trusted_keys_b";

/// Bytes of one deployment section: a flash sector.
pub const SECTOR: usize = 4096;
/// The widest span the deployment sections may cover (16 sectors).
pub const MAX_DEPLOYMENT_SPAN: u64 = 16 * SECTOR as u64;

/// Where a section is: its address and its bytes' offset and length in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Section {
    /// Load address.
    pub address: u64,
    /// Offset of its bytes in the ELF file.
    pub offset: usize,
    /// Length (one sector).
    pub len: usize,
}

/// The deployment sections of an image: slot A always; slot B and both
/// key sectors in an image built with signed updates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sections {
    /// Gain slot A.
    pub slot_a: Section,
    /// Gain slot B, key sector A and key sector B, in an image with signed updates.
    pub signed: Option<SignedSections>,
}

/// The sections only an image with signed updates has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SignedSections {
    /// Gain slot B.
    pub slot_b: Section,
    /// Key sector A.
    pub keys_a: Section,
    /// Key sector B.
    pub keys_b: Section,
}

impl Sections {
    /// Every section, in address order of their names' roles: slot A, then
    /// slot B and the key sectors where there are.
    pub fn all(&self) -> Vec<Section> {
        let mut out = vec![self.slot_a];
        if let Some(s) = self.signed {
            out.extend([s.slot_b, s.keys_a, s.keys_b]);
        }
        out
    }

    /// The address and length of the memory from the lowest section to the
    /// end of the highest (at most [`MAX_DEPLOYMENT_SPAN`]).
    pub fn span(&self) -> (u64, usize) {
        let all = self.all();
        let start = all.iter().map(|s| s.address).min().unwrap_or(self.slot_a.address);
        let end = all.iter().map(|s| s.address + s.len as u64).max().unwrap_or(start);
        // Bounded by MAX_DEPLOYMENT_SPAN when the sections were read.
        (start, (end - start) as usize)
    }
}

/// A firmware image, read and checked once.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    elf: Vec<u8>,
    sections: Sections,
    policy: GainPolicy,
    runs_filter: bool,
    takes_accelerations: bool,
    only_dimension: Option<u8>,
    reads: (u16, u16),
    board: Board,
}

/// The gain blob versions an image without the marker of those it reads
/// reads at most: it was built before version 7 (and the marker).
pub const UNMARKED_READS: (u16, u16) = (1, 6);

impl Image {
    /// Reads the image file at `path` (at most [`MAX_IMAGE_BYTES`]).
    pub fn read(path: &Path) -> Result<Self, ImageError> {
        Self::parse(read_bounded(path, MAX_IMAGE_BYTES).map_err(ImageError::Read)?)
    }

    /// Checks `elf` as a flocktune firmware image: an ELF file with gain
    /// slot A (and slot B and both key sectors, or none of them), each a
    /// whole sector inside the file and the deployment span, and the
    /// marker of the certificate policy it is built with.
    pub fn parse(elf: Vec<u8>) -> Result<Self, ImageError> {
        let file = object::File::parse(&elf[..]).map_err(|_| ImageError::NotElf)?;
        let find = |name: &'static str| -> Result<Option<Section>, ImageError> {
            let Some(section) = file.section_by_name(name) else { return Ok(None) };
            // An empty section is none: what the linker leaves of a region the image does not use.
            if section.size() == 0 {
                return Ok(None);
            }
            let bad = || ImageError::BadSection(name);
            let (offset, len) = section.file_range().ok_or_else(bad)?;
            let (Ok(offset), Ok(len)) = (usize::try_from(offset), usize::try_from(len)) else {
                return Err(bad());
            };
            // A whole sector, aligned, inside the file, and whose end is an
            // address (so no sum of an address and a length below overflows).
            if len != SECTOR
                || section.size() != SECTOR as u64
                || section.address() % SECTOR as u64 != 0
                || section.address().checked_add(SECTOR as u64).is_none()
                || offset.checked_add(len).is_none_or(|end| end > elf.len())
            {
                return Err(bad());
            }
            Ok(Some(Section { address: section.address(), offset, len }))
        };
        let slot_a = find(SLOT_SECTION)?.ok_or(ImageError::NoSlot)?;
        let signed = match (find(SLOT_B_SECTION)?, find(KEYS_SECTION)?, find(KEYS_B_SECTION)?) {
            (Some(slot_b), Some(keys_a), Some(keys_b)) => Some(SignedSections { slot_b, keys_a, keys_b }),
            (None, None, None) => None,
            _ => return Err(ImageError::PartialSections),
        };
        let sections = Sections { slot_a, signed };
        let all = sections.all();
        for (i, a) in all.iter().enumerate() {
            for b in &all[..i] {
                let apart = a.address + a.len as u64 <= b.address || b.address + b.len as u64 <= a.address;
                let files_apart = a.offset + a.len <= b.offset || b.offset + b.len <= a.offset;
                if !(apart && files_apart) {
                    return Err(ImageError::OverlappingSections);
                }
            }
        }
        let marked = board_of(&elf, &all)?;
        let board = marked.unwrap_or(Board::Mps2An386);
        // Each section where its board's map puts it: else the robot's
        // slots would not be the bytes written here.
        let expected = [
            (SLOT_SECTION, Some(sections.slot_a), DEPLOYMENT_LAYOUT.gains[0]),
            (SLOT_B_SECTION, sections.signed.map(|s| s.slot_b), DEPLOYMENT_LAYOUT.gains[1]),
            (KEYS_SECTION, sections.signed.map(|s| s.keys_a), DEPLOYMENT_LAYOUT.keys[0]),
            (KEYS_B_SECTION, sections.signed.map(|s| s.keys_b), DEPLOYMENT_LAYOUT.keys[1]),
        ];
        for (name, section, offset) in expected {
            let Some(section) = section else { continue };
            let wanted = board.section_address(offset).map(u64::from);
            if wanted != Some(section.address) {
                let (address, marked) = (section.address, marked.is_some());
                return Err(ImageError::OffBoard { section: name, board, address, marked });
            }
        }
        refuse_unloaded(&elf, &sections)?;
        refuse_shared_sectors(&file, board, &sections)?;
        let lowest = all.iter().map(|s| s.address).min().unwrap_or(0);
        let highest = all.iter().map(|s| s.address.saturating_add(s.len as u64)).max().unwrap_or(0);
        if highest - lowest > MAX_DEPLOYMENT_SPAN {
            return Err(ImageError::SectionsTooFarApart);
        }
        let find_mark = |mark: &[u8]| find_mark(&elf, mark, &all);
        let policy = find_mark(&POLICY_MARK)
            .and_then(|at| elf.get(at + POLICY_MARK.len()..at + POLICY_MARK_LEN))
            .and_then(|b| GainPolicy::new(u32::from_le_bytes([b[0], b[1], b[2], b[3]])))
            .ok_or(ImageError::NoPolicyMark)?;
        let runs_filter = find_mark(&SAFETY_FILTER_MARK).is_some();
        let takes_accelerations = find_mark(&SENT_ACCELERATIONS_MARK).is_some();
        let only_dimension = match (find_mark(&PLANAR_ONLY_MARK), find_mark(&SPATIAL_ONLY_MARK)) {
            (Some(_), None) => Some(2),
            (None, Some(_)) => Some(3),
            _ => None,
        };
        let reads = find_mark(&BLOB_VERSIONS_MARK)
            .and_then(|at| elf.get(at + BLOB_VERSIONS_MARK.len()..at + BLOB_VERSIONS_MARK_LEN))
            .map_or(UNMARKED_READS, |b| (u16::from_le_bytes([b[0], b[1]]), u16::from_le_bytes([b[2], b[3]])));
        Ok(Self { elf, sections, policy, runs_filter, takes_accelerations, only_dimension, reads, board })
    }

    /// The file's bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.elf
    }

    /// The file's bytes, owned.
    pub fn into_bytes(self) -> Vec<u8> {
        self.elf
    }

    /// The board the image is built for (mps2-an386 for an image without
    /// the board marker).
    pub fn board(&self) -> Board {
        self.board
    }

    /// Where the deployment sections are.
    pub fn sections(&self) -> Sections {
        self.sections
    }

    /// Whether the image is built with signed updates: keys, two slots, updates.
    pub fn has_signed_updates(&self) -> bool {
        self.sections.signed.is_some()
    }

    /// The certificate policy the image is built with.
    pub fn built_in_policy(&self) -> GainPolicy {
        self.policy
    }

    /// Whether the image runs the safety filter a blob asks for.
    pub fn runs_safety_filter(&self) -> bool {
        self.runs_filter
    }

    /// Whether the image takes the accelerations neighbours send in sense
    /// frames (rule S15: its marker).
    pub fn takes_sent_accelerations(&self) -> bool {
        self.takes_accelerations
    }

    /// The oldest and newest gain blob format versions the image reads
    /// (its marker's, or [`UNMARKED_READS`]).
    pub fn reads_blob_versions(&self) -> (u16, u16) {
        self.reads
    }

    /// Whether the image serves flocks of `dimension`.
    pub fn serves_dimension(&self, dimension: u8) -> bool {
        (dimension == 2 || dimension == 3) && self.only_dimension.is_none_or(|d| d == dimension)
    }

    /// The bytes of `section`.
    pub fn section(&self, section: Section) -> &[u8] {
        &self.elf[section.offset..section.offset + section.len]
    }

    /// `section` filled with `bytes` at its start and erased (0xFF) after.
    ///
    /// # Panics
    ///
    /// If `bytes` is longer than a sector (callers write blobs and key
    /// stores, each at most a quarter of one).
    pub(crate) fn write_section(&mut self, section: Section, bytes: &[u8]) {
        let sector = &mut self.elf[section.offset..section.offset + section.len];
        sector.fill(0xFF);
        sector[..bytes.len()].copy_from_slice(bytes);
    }
}

/// The board an image's marker names (none without one: an mps2-an386
/// image), read outside its deployment sections `deployment`, whose bytes
/// are data.
fn board_of(elf: &[u8], deployment: &[Section]) -> Result<Option<Board>, ImageError> {
    let mut marks = marks(elf, &BOARD_MARK, deployment);
    let Some(at) = marks.next() else { return Ok(None) };
    if marks.next().is_some() {
        return Err(ImageError::BoardMarkedTwice);
    }
    let byte = elf.get(at + BOARD_MARK_LEN - 1).copied().ok_or(ImageError::UnknownBoard(None))?;
    Board::from_mark_byte(byte).map(Some).ok_or(ImageError::UnknownBoard(Some(byte)))
}

/// Where `mark` appears in `elf` outside the deployment sections
/// `deployment` (a blob or a key store written there may hold any bytes).
fn marks<'a>(elf: &'a [u8], mark: &'a [u8], deployment: &'a [Section]) -> impl Iterator<Item = usize> + 'a {
    let inside =
        move |at: usize| deployment.iter().any(|s| at + mark.len() > s.offset && at < s.offset + s.len);
    elf.windows(mark.len()).enumerate().filter(move |(at, w)| *w == mark && !inside(*at)).map(|(at, _)| at)
}

/// Where `mark` first appears in `elf` outside the deployment sections.
fn find_mark(elf: &[u8], mark: &[u8], deployment: &[Section]) -> Option<usize> {
    marks(elf, mark, deployment).next()
}

/// Refuses an image in which a deployment section's bytes are not what a
/// load segment puts at the section's address (its physical address: where
/// a programmer writes them): the roles' names with their sections.
fn refuse_unloaded(elf: &[u8], sections: &Sections) -> Result<(), ImageError> {
    use object::read::elf::{FileHeader, ProgramHeader};
    let roles = [
        (SLOT_SECTION, Some(sections.slot_a)),
        (SLOT_B_SECTION, sections.signed.map(|s| s.slot_b)),
        (KEYS_SECTION, sections.signed.map(|s| s.keys_a)),
        (KEYS_B_SECTION, sections.signed.map(|s| s.keys_b)),
    ];
    let header = object::elf::FileHeader32::<object::Endianness>::parse(elf).ok();
    let segments =
        header.and_then(|h| Some((h.endian().ok()?, h.program_headers(h.endian().ok()?, elf).ok()?)));
    for (name, section) in roles {
        let Some(section) = section else { continue };
        let loaded = segments.is_some_and(|(endian, headers)| {
            headers.iter().any(|ph| {
                let (offset, size) = (u64::from(ph.p_offset(endian)), u64::from(ph.p_filesz(endian)));
                let (start, len) = (section.offset as u64, section.len as u64);
                ph.p_type(endian) == object::elf::PT_LOAD
                    && offset <= start
                    && start + len <= offset + size
                    && u64::from(ph.p_paddr(endian)) + (start - offset) == section.address
            })
        });
        if !loaded {
            return Err(ImageError::NotLoaded(name));
        }
    }
    Ok(())
}

/// Refuses an image with another allocated section in a flash sector that
/// holds a deployment section (the robot erases the whole sector).
fn refuse_shared_sectors(
    file: &object::File<'_>,
    board: Board,
    sections: &Sections,
) -> Result<(), ImageError> {
    let roles = [
        (KEYS_B_SECTION, sections.signed.map(|s| s.keys_b)),
        (SLOT_B_SECTION, sections.signed.map(|s| s.slot_b)),
        (KEYS_SECTION, sections.signed.map(|s| s.keys_a)),
        (SLOT_SECTION, Some(sections.slot_a)),
    ];
    for section in file.sections() {
        let allocated = matches!(section.flags(), object::SectionFlags::Elf { sh_flags }
            if sh_flags & u64::from(object::elf::SHF_ALLOC) != 0);
        let name = section.name_bytes().unwrap_or_default();
        if !allocated || section.size() == 0 || roles.iter().any(|(role, _)| role.as_bytes() == name) {
            continue;
        }
        let (start, end) = (section.address(), section.address().saturating_add(section.size()));
        for (sector, (role, present)) in board.deployment_sectors().iter().zip(roles) {
            let (low, high) = (u64::from(sector.address), u64::from(sector.address) + u64::from(sector.len));
            if present.is_some() && start < high && low < end {
                let name = String::from_utf8_lossy(&name[..name.len().min(64)]).into_owned();
                return Err(ImageError::SharesSector { section: name, deployment: role, sector: low });
            }
        }
    }
    Ok(())
}
