//! The A/B gain slots and key sectors on a simulated NOR flash that loses
//! power at every program and erase step of an update: after each cut the
//! robot boots on a valid gain set and key set, the old or the new one,
//! never none.

use embedded_storage::nor_flash::{ErrorType, NorFlash, NorFlashErrorKind, ReadNorFlash};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::slots::{KeyBoot, Layout, SlotId, Slots, SlotsError};
use flocktune_firmware::deploy::trust::{
    seal, KeyStoreError, PublicKey, Signer, TrustError, TrustedKeys, MAX_SIGNED_LEN,
};

mod common;
use common::{PowerLost, SimFlash, Tear, SECTOR};

fn key() -> salty::Keypair {
    salty::Keypair::from(&[9u8; 32])
}

fn keys() -> TrustedKeys {
    common::trusting_keys(&[PublicKey(key().public.to_bytes())])
}

/// A signed blob of `record(seed)` with `sequence`.
fn signed(seed: u64, sequence: u32) -> Vec<u8> {
    common::signed_by(&key(), seed, sequence)
}

fn slots(flash: SimFlash) -> Slots<SimFlash> {
    Slots::new(flash, common::LAYOUT).unwrap()
}

/// The seed and sequence of the blob boot picks, and its slot.
fn booted(flash: SimFlash) -> (SlotId, u64, u32) {
    let mut s = slots(SimFlash { budget: None, ..flash });
    let boot = s.boot(Some(&keys())).unwrap();
    let (slot, opened) = boot.active.expect("a valid gain set");
    (slot, opened.blob.record().seed, opened.signer.sequence().unwrap())
}

/// A flash with `old` installed in slot A (and B erased).
fn with_old(old: &[u8]) -> SimFlash {
    let mut s = slots(SimFlash::new());
    s.install(SlotId::A, old, Some(&keys())).unwrap();
    s.into_flash()
}

#[test]
fn an_update_goes_to_the_other_slot_and_boot_takes_the_newest() {
    let old = signed(1, 1);
    let mut s = slots(with_old(&old));
    let boot = s.boot(Some(&keys())).unwrap();
    let (active, opened) = boot.active.unwrap();
    assert_eq!((active, opened.signer.sequence()), (SlotId::A, Some(1)));
    assert!(matches!(boot.refused, [None, Some(TrustError::Blob(_))]));
    let new = signed(2, 2);
    let installed = s.install(active.other(), &new, Some(&keys())).unwrap();
    assert!(matches!(installed.signer, Signer::Verified { sequence: 2, .. }));
    assert_eq!(booted(s.into_flash()), (SlotId::B, 2, 2));
    // Another update goes back to A; B, now running, is untouched.
    let mut s = slots(with_old(&old));
    s.install(SlotId::B, &new, Some(&keys())).unwrap();
    s.install(SlotId::A, &signed(3, 3), Some(&keys())).unwrap();
    let flash = s.into_flash();
    assert_eq!(flash.mem[SECTOR..SECTOR + new.len()], new[..]);
    assert_eq!(booted(flash), (SlotId::A, 3, 3));
}

#[test]
fn a_power_cut_at_any_step_of_an_update_boots_the_old_or_the_new_gains() {
    let old = signed(1, 1);
    let new = signed(2, 2);
    // The steps of one update: one erase, then one write per 64 bytes.
    let probe = slots(with_old(&old));
    let before = probe.into_flash().operations;
    let mut probe = slots(with_old(&old));
    probe.install(SlotId::B, &new, Some(&keys())).unwrap();
    let steps = probe.into_flash().operations - before;
    assert_eq!(steps, 1 + new.len().div_ceil(64));
    let mut outcomes = [0usize; 2];
    for cut_after in 1..=steps {
        for tear in [Tear::None, Tear::Half, Tear::AllButLast] {
            let mut flash = with_old(&old);
            flash.budget = Some(cut_after);
            flash.tear = tear;
            let mut s = slots(flash);
            let result = s.install(SlotId::B, &new, Some(&keys()));
            assert!(matches!(result, Err(SlotsError::Flash(NorFlashErrorKind::Other))), "{result:?}");
            let flash = s.into_flash();
            let complete = flash.mem[SECTOR..SECTOR + new.len()] == new[..];
            let booted = booted(flash);
            // Cut before the blob's last byte was written: the old gains,
            // untouched; after it (only erased padding left), the new ones.
            let expected = if complete { (SlotId::B, 2, 2) } else { (SlotId::A, 1, 1) };
            assert_eq!(booted, expected, "cut in step {cut_after} ({tear:?})");
            outcomes[usize::from(complete)] += 1;
        }
    }
    // With power to spare, the new gains.
    let mut flash = with_old(&old);
    flash.budget = Some(steps + 1);
    let mut s = slots(flash);
    s.install(SlotId::B, &new, Some(&keys())).unwrap();
    assert_eq!(booted(s.into_flash()), (SlotId::B, 2, 2));
    // Every cut but the last step's "all but the last (padding) byte" keeps the old gains.
    let padded = new.len() % 4 != 0;
    assert_eq!(outcomes, [3 * steps - usize::from(padded), usize::from(padded)]);
}

#[test]
fn a_cut_while_replacing_the_older_slot_keeps_the_newer_one() {
    // A holds sequence 1, B sequence 2 (running); the next update erases A.
    let mut s = slots(with_old(&signed(1, 1)));
    s.install(SlotId::B, &signed(2, 2), Some(&keys())).unwrap();
    let two = s.into_flash();
    let new = signed(3, 3);
    for cut_after in 1..=(1 + new.len().div_ceil(64)) {
        let mut flash =
            SimFlash { mem: two.mem.clone(), budget: Some(cut_after), tear: Tear::Half, operations: 0 };
        flash.budget = Some(cut_after);
        let mut s = slots(flash);
        assert!(s.install(SlotId::A, &new, Some(&keys())).is_err());
        assert_eq!(booted(s.into_flash()), (SlotId::B, 2, 2), "cut in step {cut_after}");
    }
}

#[test]
fn a_slot_that_reads_back_wrong_is_not_reported_installed() {
    // A flash that cannot set bits: programming over a non-erased byte
    // leaves the AND of both, which the read-back catches.
    let flash = with_old(&signed(1, 1));
    struct NoErase(SimFlash);
    impl ErrorType for NoErase {
        type Error = PowerLost;
    }
    impl ReadNorFlash for NoErase {
        const READ_SIZE: usize = 1;
        fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), PowerLost> {
            self.0.read(offset, bytes)
        }
        fn capacity(&self) -> usize {
            self.0.capacity()
        }
    }
    impl NorFlash for NoErase {
        const WRITE_SIZE: usize = 4;
        const ERASE_SIZE: usize = SECTOR;
        fn erase(&mut self, _: u32, _: u32) -> Result<(), PowerLost> {
            Ok(()) // claims success, erases nothing
        }
        fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), PowerLost> {
            self.0.write(offset, bytes)
        }
    }
    let mut broken = Slots::new(NoErase(flash), common::LAYOUT).unwrap();
    assert_eq!(
        broken.install(SlotId::A, &signed(2, 2), Some(&keys())).unwrap_err(),
        SlotsError::ReadBack(SlotId::A)
    );
}

#[test]
fn boot_runs_the_higher_sequence_and_a_on_a_tie_and_nothing_when_nothing_is_valid() {
    assert!(slots(SimFlash::new()).boot(Some(&keys())).unwrap().active.is_none());
    let mut s = slots(SimFlash::new());
    s.install(SlotId::A, &signed(1, 4), Some(&keys())).unwrap();
    s.install(SlotId::B, &signed(2, 4), Some(&keys())).unwrap();
    assert_eq!(booted(s.into_flash()), (SlotId::A, 1, 4), "a tie goes to A");
    let mut s = slots(SimFlash::new());
    s.install(SlotId::A, &signed(1, 5), Some(&keys())).unwrap();
    s.install(SlotId::B, &signed(2, 4), Some(&keys())).unwrap();
    assert_eq!(booted(s.into_flash()), (SlotId::A, 1, 5), "the higher sequence, in A");
    let mut s = slots(SimFlash::new());
    s.install(SlotId::A, &signed(1, 4), Some(&keys())).unwrap();
    s.install(SlotId::B, &signed(2, 5), Some(&keys())).unwrap();
    assert_eq!(booted(s.into_flash()), (SlotId::B, 2, 5), "the higher sequence, in B");
}

/// Boot as firmware of another range of blob format versions boots
/// (`Slots::boot_reading`, how a host models an image by its versions
/// marker): a slot of a version it does not read is refused as that, and
/// the other slot runs if it reads that one.
#[test]
fn boot_reading_a_range_of_versions_skips_a_slot_of_another_version() {
    use flocktune_firmware::control::safety::sampled::{Cooperation, World};
    use flocktune_firmware::deploy::blob::BlobError;
    use flocktune_shared::conditions::UpdateRule;
    use flocktune_shared::robot::Disturbance;
    // Slot B newer, and of version 7 (gains under the braking check).
    let braking = flocktune_shared::GainRecord {
        robot: flocktune_shared::RobotModel { max_accel: Some(100.0), ..flocktune_shared::RobotModel::PAPER },
        safety: Some(flocktune_shared::SafetySettings::DEFAULT),
        world: Some(World {
            dt: 0.02,
            update: UpdateRule::Exact,
            disturbance: Disturbance::NONE,
            cooperation: Cooperation::Braking,
            sight: None,
        }),
        ..common::record(2)
    };
    let blob = common::encoded(&braking);
    assert_eq!(u16::from_le_bytes([blob[4], blob[5]]), 7);
    let pair = key();
    let id = PublicKey(pair.public.to_bytes()).id();
    let mut out = [0u8; MAX_SIGNED_LEN];
    let len = seal(&blob, 5, id, common::fleet(), |m| pair.sign(m).to_bytes(), &mut out).unwrap();
    let mut s = slots(SimFlash::new());
    s.install(SlotId::A, &signed(1, 4), Some(&keys())).unwrap();
    s.install(SlotId::B, &out[..len], Some(&keys())).unwrap();
    let pick =
        |boot: flocktune_firmware::deploy::slots::Boot| boot.active.map(|(slot, o)| (slot, o.blob.version()));
    assert_eq!(pick(s.boot(Some(&keys())).unwrap()), Some((SlotId::B, 7)));
    assert_eq!(pick(s.boot_reading(Some(&keys()), 1..=7).unwrap()), Some((SlotId::B, 7)));
    // Firmware reading up to 6 runs slot A, and says why not B.
    let boot = s.boot_reading(Some(&keys()), 1..=6).unwrap();
    assert!(matches!(boot.refused, [None, Some(TrustError::Blob(BlobError::UnsupportedVersion(7)))]));
    assert_eq!(pick(boot), Some((SlotId::A, 6)));
    // Reading 7 alone, slot A's version 6 is refused: B runs.
    assert_eq!(pick(s.boot_reading(Some(&keys()), 7..=7).unwrap()), Some((SlotId::B, 7)));
    assert!(s.boot_reading(Some(&keys()), 8..=9).unwrap().active.is_none());
}

#[test]
fn layouts_that_are_not_four_whole_separate_sectors_are_refused() {
    let new = |gains, keys, len| Slots::new(SimFlash::new(), Layout { gains, keys, len }).err();
    assert_eq!(new([0, 4096], [8192, 12288], 4096), None);
    assert_eq!(new([0, 0], [8192, 12288], 4096), Some(SlotsError::Layout));
    assert_eq!(new([0, 4096], [4096, 12288], 4096), Some(SlotsError::Layout), "a key sector on a slot");
    assert_eq!(new([0, 4096], [8192, 8192], 4096), Some(SlotsError::Layout));
    assert_eq!(new([0, 2048], [8192, 12288], 4096), Some(SlotsError::Layout));
    assert_eq!(new([0, 4096], [8192, 12288], 8192), Some(SlotsError::Layout));
    assert_eq!(new([4096, 8192], [12288, 16384], 4096), Some(SlotsError::Layout), "past the end");
    let mut s = slots(SimFlash::new());
    assert_eq!(
        s.install(SlotId::A, &[0; MAX_SIGNED_LEN + 1], None).unwrap_err(),
        SlotsError::TooLong(MAX_SIGNED_LEN + 1)
    );
}

/// `keys()` at another epoch.
fn keys_at(epoch: u32) -> TrustedKeys {
    TrustedKeys::new(keys().keys(), common::fleet(), epoch, 1, GainPolicy::DEFAULT).unwrap()
}

#[test]
fn boot_trusts_the_newest_valid_key_set_and_nothing_when_one_is_corrupt() {
    assert_eq!(slots(SimFlash::new()).boot_keys().unwrap(), KeyBoot::Erased);
    let mut s = slots(SimFlash::new());
    s.install_keys(SlotId::A, &keys_at(1)).unwrap();
    assert_eq!(s.boot_keys().unwrap(), KeyBoot::Keys(SlotId::A, keys_at(1)));
    s.install_keys(SlotId::B, &keys_at(2)).unwrap();
    assert_eq!(s.boot_keys().unwrap(), KeyBoot::Keys(SlotId::B, keys_at(2)));
    s.install_keys(SlotId::A, &keys_at(2)).unwrap();
    assert_eq!(s.boot_keys().unwrap(), KeyBoot::Keys(SlotId::A, keys_at(2)), "a tie goes to A");
    // A corrupt store beside a valid one: the valid one.
    let mut flash = s.into_flash();
    flash.mem[common::LAYOUT.keys[1] as usize + 40] ^= 1;
    let mut s = slots(flash);
    assert_eq!(s.boot_keys().unwrap(), KeyBoot::Keys(SlotId::A, keys_at(2)));
    // A corrupt store beside an erased one: nothing is trusted.
    let mut flash = s.into_flash();
    let a = common::LAYOUT.keys[0] as usize;
    flash.mem[a + 40] ^= 1;
    flash.mem[common::LAYOUT.keys[1] as usize..][..SECTOR].fill(0xFF);
    assert_eq!(slots(flash).boot_keys().unwrap(), KeyBoot::Corrupt(KeyStoreError::BadCrc));
}

#[test]
fn a_power_cut_at_any_step_of_a_key_rotation_keeps_the_old_or_the_new_keys() {
    let mut s = slots(SimFlash::new());
    s.install_keys(SlotId::A, &keys_at(1)).unwrap();
    let before = s.into_flash();
    let mut probe = slots(SimFlash { operations: 0, ..before.clone() });
    probe.install_keys(SlotId::B, &keys_at(2)).unwrap();
    let steps = probe.into_flash().operations;
    assert_eq!(steps, 1 + 68usize.div_ceil(64), "an erase and two page writes");
    for cut_after in 1..=steps {
        for tear in [Tear::None, Tear::Half, Tear::AllButLast] {
            let flash = SimFlash { budget: Some(cut_after), tear, operations: 0, ..before.clone() };
            let mut s = slots(flash);
            assert!(s.install_keys(SlotId::B, &keys_at(2)).is_err());
            let mut s = slots(SimFlash { budget: None, ..s.into_flash() });
            assert_eq!(
                s.boot_keys().unwrap(),
                KeyBoot::Keys(SlotId::A, keys_at(1)),
                "cut {cut_after} {tear:?}"
            );
        }
    }
}
