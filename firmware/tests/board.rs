//! The STM32F405 board's gain slots and key sectors on a model of the
//! chip's flash (RM0090 section 3: twelve erase sectors of 16, 64 and
//! 128 KiB, an erase sets a whole sector to 0xFF, programming can only
//! clear bits, a power cut tears the operation it falls in), through the
//! map the board image uses (`DeploymentFlash`): updates and key rotations
//! land in sectors 1 to 4 alone, at the addresses `memory-stm32f405.x`
//! gives, and a power cut at any step leaves the old or the new gains.
//! QEMU's netduinoplus2 models no flash controller, so this is where that
//! path is tested.

use embedded_storage::nor_flash::{NorFlash, NorFlashErrorKind, ReadNorFlash};
use flocktune_firmware::deploy::board::{
    Board, ChipFlash, DeploymentFlash, DeploymentFlashError, DEPLOYMENT_LAYOUT, SECTION_LEN,
    STM32F405_SECTORS,
};
use flocktune_firmware::deploy::slots::{SlotId, Slots, SlotsError};
use flocktune_firmware::deploy::trust::{PublicKey, TrustedKeys};

mod common;
use common::{PowerLost, Tear};

/// The chip's flash base address.
const BASE: u32 = 0x0800_0000;
/// What the model fills the code sectors with, to see they stay untouched.
const CODE: u8 = 0x5A;

/// A model of the STM32F405's 1 MiB flash and its controller: erase by
/// sector number, program bytes, and a power cut after `budget`
/// operations that tears the one it falls in as `tear` says.
#[derive(Clone, Debug)]
struct ChipModel {
    mem: Vec<u8>,
    budget: Option<usize>,
    tear: Tear,
    operations: usize,
    /// Sector numbers erased, in order.
    erased: Vec<u8>,
}

impl ChipModel {
    /// A chip whose code sectors (0 and 5 to 11) hold a pattern and whose
    /// deployment sectors are erased.
    fn new() -> Self {
        let mut mem = vec![CODE; 1024 * 1024];
        for s in &STM32F405_SECTORS[1..=4] {
            let from = (s.address - BASE) as usize;
            mem[from..from + s.len as usize].fill(0xFF);
        }
        Self { mem, budget: None, tear: Tear::None, operations: 0, erased: Vec::new() }
    }

    /// Counts an operation of `len` bytes: `Some(n)` when power goes after n.
    fn step(&mut self, len: usize) -> Result<Option<usize>, PowerLost> {
        common::power_step(&mut self.budget, self.tear, &mut self.operations, len)
    }

    fn code_untouched(&self) -> bool {
        STM32F405_SECTORS.iter().filter(|s| !(1..=4).contains(&s.number)).all(|s| {
            let from = (s.address - BASE) as usize;
            self.mem[from..from + s.len as usize].iter().all(|&b| b == CODE)
        })
    }
}

impl ChipFlash for ChipModel {
    type Error = PowerLost;

    fn erase_sector(&mut self, number: u8) -> Result<(), PowerLost> {
        let sector = STM32F405_SECTORS[usize::from(number)];
        let len = sector.len as usize;
        // A torn erase leaves the section itself part erased, part old.
        let cut = self.step(SECTION_LEN as usize)?;
        self.erased.push(number);
        let from = (sector.address - BASE) as usize;
        self.mem[from..from + cut.unwrap_or(len)].fill(0xFF);
        cut.map_or(Ok(()), |_| Err(PowerLost))
    }

    fn program(&mut self, address: u32, bytes: &[u8]) -> Result<(), PowerLost> {
        // DeploymentFlash programs whole words (WRITE_SIZE 4).
        assert!(address % 4 == 0 && bytes.len() % 4 == 0, "{address:#x} {}", bytes.len());
        let cut = self.step(bytes.len())?;
        let from = (address - BASE) as usize;
        let done = cut.unwrap_or(bytes.len());
        for (m, b) in self.mem[from..from + done].iter_mut().zip(bytes) {
            *m &= b;
        }
        cut.map_or(Ok(()), |_| Err(PowerLost))
    }

    fn read(&mut self, address: u32, bytes: &mut [u8]) {
        let from = (address - BASE) as usize;
        bytes.copy_from_slice(&self.mem[from..from + bytes.len()]);
    }
}

type BoardSlots = Slots<DeploymentFlash<ChipModel>>;

fn key() -> salty::Keypair {
    salty::Keypair::from(&[7u8; 32])
}

fn keys() -> TrustedKeys {
    common::trusting_keys(&[PublicKey(key().public.to_bytes())])
}

fn signed(seed: u64, sequence: u32) -> Vec<u8> {
    common::signed_by(&key(), seed, sequence)
}

fn slots(chip: ChipModel) -> BoardSlots {
    Slots::new(DeploymentFlash::new(Board::Stm32f405, chip), DEPLOYMENT_LAYOUT).unwrap()
}

/// The slot, seed and sequence boot runs.
fn booted(chip: ChipModel) -> (SlotId, u64, u32) {
    let mut s = slots(ChipModel { budget: None, ..chip });
    let (slot, opened) = s.boot(Some(&keys())).unwrap().active.expect("a valid gain set");
    (slot, opened.blob.record().seed, opened.signer.sequence().unwrap())
}

/// A chip with `old` in slot A, and an older blob (sequence 0) left in slot B.
fn with_old(old: &[u8]) -> ChipModel {
    let mut s = slots(ChipModel::new());
    s.install(SlotId::B, &signed(3, 0), Some(&keys())).unwrap();
    s.install(SlotId::A, old, Some(&keys())).unwrap();
    s.into_flash().into_chip()
}

#[test]
fn slots_and_keys_land_in_sectors_1_to_4_at_the_memory_maps_addresses() {
    let mut s = slots(ChipModel::new());
    s.install_keys(SlotId::B, &keys()).unwrap();
    s.install(SlotId::A, &signed(1, 1), Some(&keys())).unwrap();
    s.install(SlotId::B, &signed(2, 2), Some(&keys())).unwrap();
    let chip = s.into_flash().into_chip();
    // Slot A at sector 4 (0x0801_0000), slot B at sector 2 (0x0800_8000),
    // key sector B at sector 1 (0x0800_4000), as memory-stm32f405.x has them.
    let at = |address: u32, len: usize| &chip.mem[(address - BASE) as usize..][..len];
    let (a, b) = (signed(1, 1), signed(2, 2));
    assert_eq!(at(0x0801_0000, a.len()), &a[..]);
    assert_eq!(at(0x0800_8000, b.len()), &b[..]);
    assert!(at(0x0800_4000, 16).iter().any(|&x| x != 0xFF), "key sector B written");
    assert!(at(0x0800_C000, SECTION_LEN as usize).iter().all(|&x| x == 0xFF), "key sector A untouched");
    // Only the deployment sectors were erased, each whole; the code is intact.
    assert_eq!(chip.erased, [1, 4, 2]);
    assert!(chip.code_untouched());
    assert_eq!(booted(chip), (SlotId::B, 2, 2));
}

#[test]
fn a_power_cut_at_any_step_of_an_update_on_the_chip_boots_the_old_or_the_new_gains() {
    let (old, new) = (signed(1, 1), signed(2, 2));
    let before = with_old(&old).operations;
    let mut probe = slots(with_old(&old));
    probe.install(SlotId::B, &new, Some(&keys())).unwrap();
    let steps = probe.into_flash().into_chip().operations - before;
    assert_eq!(steps, 1 + new.len().div_ceil(64), "one sector erase, then one program per 64 bytes");
    let mut outcomes = [0usize; 2];
    for cut_after in 1..=steps {
        for tear in [Tear::None, Tear::Half, Tear::AllButLast] {
            let mut chip = with_old(&old);
            (chip.budget, chip.tear) = (Some(cut_after), tear);
            let mut s = slots(chip);
            let result = s.install(SlotId::B, &new, Some(&keys()));
            assert!(matches!(result, Err(SlotsError::Flash(NorFlashErrorKind::Other))), "{result:?}");
            let chip = s.into_flash().into_chip();
            assert!(chip.code_untouched(), "cut in step {cut_after}");
            let complete = chip.mem[0x8000..0x8000 + new.len()] == new[..];
            let expected = if complete { (SlotId::B, 2, 2) } else { (SlotId::A, 1, 1) };
            assert_eq!(booted(chip), expected, "cut in step {cut_after} ({tear:?})");
            outcomes[usize::from(complete)] += 1;
        }
    }
    // Every cut keeps the old gains, but the one that tears off only the
    // last word's padding (when the blob does not fill its last word).
    let padded = usize::from(new.len() % 4 != 0);
    assert_eq!(outcomes, [3 * steps - padded, padded]);
}

#[test]
fn the_map_refuses_ranges_outside_the_sections_and_hands_the_chips_errors_back() {
    let mut flash = DeploymentFlash::new(Board::Stm32f405, ChipModel::new());
    assert_eq!(flash.capacity(), 4 * SECTION_LEN as usize);
    let range = |e: DeploymentFlashError<PowerLost>| match e {
        DeploymentFlashError::Range(kind) => kind,
        other => panic!("{other:?}"),
    };
    assert_eq!(range(flash.erase(0, SECTION_LEN + 1).unwrap_err()), NorFlashErrorKind::NotAligned);
    assert_eq!(range(flash.erase(0, 5 * SECTION_LEN).unwrap_err()), NorFlashErrorKind::OutOfBounds);
    assert_eq!(range(flash.write(2, &[0; 4]).unwrap_err()), NorFlashErrorKind::NotAligned);
    assert_eq!(range(flash.write(4 * SECTION_LEN, &[0; 4]).unwrap_err()), NorFlashErrorKind::OutOfBounds);
    let mut buf = [0u8; 8];
    assert_eq!(range(flash.read(4 * SECTION_LEN - 4, &mut buf).unwrap_err()), NorFlashErrorKind::OutOfBounds);
    // A write across two sections lands at both sectors' starts.
    flash.write(SECTION_LEN - 4, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap();
    flash.read(SECTION_LEN - 4, &mut buf).unwrap();
    assert_eq!(buf, [1, 2, 3, 4, 5, 6, 7, 8]);
    let chip = flash.into_chip();
    assert_eq!(chip.mem[0x4000 + 4092..0x4000 + 4096], [1, 2, 3, 4]);
    assert_eq!(chip.mem[0x8000..0x8004], [5, 6, 7, 8]);
    // The chip's error comes back as such.
    let mut chip = ChipModel::new();
    chip.budget = Some(0);
    let mut flash = DeploymentFlash::new(Board::Stm32f405, chip);
    assert!(matches!(flash.erase(0, SECTION_LEN), Err(DeploymentFlashError::Chip(PowerLost))));
}
