//! The keys an image trusts and the policy it holds gains to, as
//! `flocktune flash --trust` provisions them into the image's key sector,
//! or a signed key set rotates them (format: `docs/wire-format.md`).
//!
//! ```text
//! offset  size  field
//! 0       4     magic "FTKS"
//! 4       1     format version (2)
//! 5       1     key count k, 1 to MAX_TRUSTED_KEYS (4)
//! 6       1     threshold t, 1 to k: signatures a key set must carry from these keys
//! 7       1     zero
//! 8       16    fleet id: the deployment, its name zero-padded
//! 24      4     epoch, u32 little-endian: a new key set must have a higher one
//! 28      4     the fewest trials a certificate may rest on, u32 little-endian, at least 1
//! 32      32 k  Ed25519 public keys (RFC 8032 encoding), no two alike
//! 32 + 32k 4    CRC-32/ISO-HDLC of bytes 0 .. 32 + 32 k, u32 little-endian
//! ```
//!
//! An erased sector (its first four bytes 0xFF) holds no keys: an image
//! built for signed gains then runs none (it fails closed). Any other
//! content that does not decode is a corrupt key store, and an image with
//! one trusts nothing.

use core::fmt;
use crc::{Crc, CRC_32_ISO_HDLC};

use crate::deploy::policy::GainPolicy;

/// The first four bytes of a key store.
pub const KEYS_MAGIC: [u8; 4] = *b"FTKS";
/// The key store's format version.
pub const KEYS_VERSION: u8 = 2;
/// The most keys an image trusts.
pub const MAX_TRUSTED_KEYS: usize = 4;
/// Bytes of an Ed25519 public key.
pub const PUBLIC_KEY_LEN: usize = 32;
/// Bytes of a key id: the first bytes of the public key it names.
pub const KEY_ID_LEN: usize = 8;
/// Magic, version, count, threshold, fleet, epoch and policy.
const HEADER_LEN: usize = 32;
/// Bytes of a fleet id.
pub const FLEET_ID_LEN: usize = 16;
/// The largest key store (164 bytes): what the key sector must hold.
pub const MAX_KEY_STORE_LEN: usize = HEADER_LEN + MAX_TRUSTED_KEYS * PUBLIC_KEY_LEN + 4;

const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// An Ed25519 public key, as RFC 8032 encodes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PublicKey(pub [u8; PUBLIC_KEY_LEN]);

impl PublicKey {
    /// The key's id: its first [`KEY_ID_LEN`] bytes.
    ///
    /// ```
    /// use flocktune_firmware::deploy::trust::{KeyId, PublicKey};
    /// let mut bytes = [0u8; 32];
    /// bytes[..8].copy_from_slice(&[0xd7, 0x5a, 0x98, 0x01, 0x82, 0xb1, 0x0a, 0xb7]);
    /// assert_eq!(PublicKey(bytes).id().to_string(), "d75a980182b10ab7");
    /// ```
    pub fn id(&self) -> KeyId {
        let mut id = [0u8; KEY_ID_LEN];
        id.copy_from_slice(&self.0[..KEY_ID_LEN]);
        KeyId(id)
    }

    /// Whether the bytes are a key a signature can be trusted against: the
    /// canonical encoding of a point of the curve that is not of small
    /// order. A small-order point (the identity among them) would verify a
    /// signature anyone can make without a secret (R = B, S = 1 checks
    /// against the identity for every message), so such a key is refused.
    pub fn is_valid(&self) -> bool {
        let Ok(point) = salty::CompressedY(self.0).decompressed() else { return false };
        if point.compressed().0 != self.0 {
            return false;
        }
        let twice = &point + &point;
        let four = &twice + &twice;
        let eight = &four + &four;
        let mut identity = [0u8; PUBLIC_KEY_LEN];
        identity[0] = 1;
        eight.compressed().0 != identity
    }
}

/// Names a public key in a signed blob and in messages: the key's first
/// eight bytes, written as 16 hexadecimal digits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct KeyId(pub [u8; KEY_ID_LEN]);

impl fmt::Display for KeyId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        flocktune_shared::digits::write_hex(f, &self.0)
    }
}

impl KeyId {
    /// Reads 16 hexadecimal digits (either case); `None` for anything else.
    ///
    /// ```
    /// use flocktune_firmware::deploy::trust::KeyId;
    /// let id = KeyId::parse("D75a980182b10ab7").unwrap();
    /// assert_eq!(id.to_string(), "d75a980182b10ab7");
    /// assert_eq!(KeyId::parse("d75a980182b10ab"), None);
    /// ```
    pub fn parse(text: &str) -> Option<Self> {
        let digits = text.as_bytes();
        if digits.len() != 2 * KEY_ID_LEN {
            return None;
        }
        let mut id = [0u8; KEY_ID_LEN];
        for (byte, pair) in id.iter_mut().zip(digits.chunks_exact(2)) {
            *byte = (hex_digit(pair[0])? << 4) | hex_digit(pair[1])?;
        }
        Some(Self(id))
    }
}

/// The value of one hexadecimal digit.
pub(crate) const fn hex_digit(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

/// A fleet: the deployment a robot belongs to and a signed blob is for,
/// named by 1 to 16 bytes of lowercase letters, digits, `.`, `_` and `-`
/// (stored zero-padded). A robot provisioned for one fleet refuses gains
/// and key sets signed for another, even by a key it trusts.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct FleetId([u8; FLEET_ID_LEN]);

impl FleetId {
    /// The fleet named `name`; `None` if the name is empty, longer than 16
    /// bytes or holds a byte other than `a-z`, `0-9`, `.`, `_` and `-`.
    ///
    /// ```
    /// use flocktune_firmware::deploy::trust::FleetId;
    /// let fleet = FleetId::new("warehouse-a").unwrap();
    /// assert_eq!(fleet.name(), "warehouse-a");
    /// assert_eq!(FleetId::from_bytes(fleet.to_bytes()), Some(fleet));
    /// assert!(FleetId::new("").is_none() && FleetId::new("Warehouse").is_none());
    /// assert!(FleetId::new("a-fleet-name-too-long").is_none());
    /// ```
    pub fn new(name: &str) -> Option<Self> {
        let bytes = name.as_bytes();
        if bytes.is_empty() || bytes.len() > FLEET_ID_LEN || !bytes.iter().all(|&b| fleet_byte(b)) {
            return None;
        }
        let mut id = [0u8; FLEET_ID_LEN];
        id[..bytes.len()].copy_from_slice(bytes);
        Some(Self(id))
    }

    /// The fleet stored as `bytes` (its name, then zeros); `None` for
    /// anything else.
    pub fn from_bytes(bytes: [u8; FLEET_ID_LEN]) -> Option<Self> {
        let len = bytes.iter().position(|&b| b == 0).unwrap_or(FLEET_ID_LEN);
        let (name, rest) = bytes.split_at(len);
        if name.is_empty() || !name.iter().all(|&b| fleet_byte(b)) || rest.iter().any(|&b| b != 0) {
            return None;
        }
        Some(Self(bytes))
    }

    /// The stored form: the name, zero-padded.
    pub const fn to_bytes(self) -> [u8; FLEET_ID_LEN] {
        self.0
    }

    /// The fleet's name.
    pub fn name(&self) -> &str {
        let len = self.0.iter().position(|&b| b == 0).unwrap_or(FLEET_ID_LEN);
        // Only ASCII bytes get in (new, from_bytes).
        core::str::from_utf8(&self.0[..len]).unwrap_or("")
    }
}

/// Whether `b` may appear in a fleet's name.
const fn fleet_byte(b: u8) -> bool {
    matches!(b, b'a'..=b'z' | b'0'..=b'9' | b'.' | b'_' | b'-')
}

impl fmt::Display for FleetId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Debug for FleetId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "FleetId({:?})", self.name())
    }
}

/// Why a key store was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum KeyStoreError {
    /// Fewer bytes than the header or its key count call for.
    Truncated {
        /// Bytes the store needs.
        needed: usize,
        /// Bytes there are.
        found: usize,
    },
    /// The first four bytes are neither "FTKS" nor erased flash.
    BadMagic,
    /// A key store format this firmware does not know (version 1, from
    /// before fleets: provision the image again).
    UnsupportedVersion(u8),
    /// The count is zero or above [`MAX_TRUSTED_KEYS`].
    KeyCount(u8),
    /// The threshold is zero or above the key count.
    Threshold(u8),
    /// A byte the format keeps zero is not.
    Reserved,
    /// The fleet id is not a fleet's name, zero-padded.
    Fleet,
    /// The policy asks for zero trials.
    MinTrials,
    /// The CRC does not match: the store is corrupt.
    BadCrc,
    /// The key at this index (from 0) is not a point of the curve, not
    /// canonically encoded, or of small order (a key anyone could sign for).
    InvalidKey(u8),
    /// The key at this index (from 0) repeats an earlier one, or shares its id.
    DuplicateKey(u8),
}

impl fmt::Display for KeyStoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { needed, found } => {
                write!(f, "truncated key store: {found} bytes, {needed} needed")
            }
            Self::BadMagic => f.write_str("not a key store (bad magic)"),
            Self::UnsupportedVersion(v) => {
                write!(
                    f,
                    "key store format version {v} is not supported (this firmware reads {KEYS_VERSION}; \
                     provision the image again with flocktune flash --trust)"
                )
            }
            Self::KeyCount(n) => write!(f, "key store holds {n} keys, must hold 1 to {MAX_TRUSTED_KEYS}"),
            Self::Threshold(t) => write!(f, "key store: threshold {t}, must be 1 to its key count"),
            Self::Reserved => f.write_str("key store: a reserved byte is not zero"),
            Self::Fleet => f.write_str("key store: the fleet id is not a fleet's name"),
            Self::MinTrials => f.write_str("key store: the policy asks for zero trials"),
            Self::BadCrc => f.write_str("corrupt key store (CRC does not match)"),
            Self::InvalidKey(i) => {
                write!(f, "key store: key {i} is not an Ed25519 public key anyone must hold a secret for")
            }
            Self::DuplicateKey(i) => write!(f, "key store: key {i} has the id of an earlier key"),
        }
    }
}

impl core::error::Error for KeyStoreError {}

/// The keys an image trusts, for one fleet: one to [`MAX_TRUSTED_KEYS`]
/// valid Ed25519 public keys with distinct ids, the threshold of them a
/// new key set must be signed by, the key set's epoch, and the policy
/// gains are held to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TrustedKeys {
    keys: heapless::Vec<PublicKey, MAX_TRUSTED_KEYS>,
    fleet: FleetId,
    epoch: u32,
    threshold: u8,
    policy: GainPolicy,
}

impl TrustedKeys {
    /// Checks a key set as [`TrustedKeys::read`] checks a stored one.
    pub fn new(
        keys: &[PublicKey],
        fleet: FleetId,
        epoch: u32,
        threshold: u8,
        policy: GainPolicy,
    ) -> Result<Self, KeyStoreError> {
        let count = u8::try_from(keys.len()).unwrap_or(u8::MAX);
        if keys.is_empty() || keys.len() > MAX_TRUSTED_KEYS {
            return Err(KeyStoreError::KeyCount(count));
        }
        if threshold == 0 || threshold > count {
            return Err(KeyStoreError::Threshold(threshold));
        }
        let mut out = heapless::Vec::new();
        for (i, key) in keys.iter().enumerate() {
            // i < MAX_TRUSTED_KEYS, so it fits a u8.
            let index = i as u8;
            if !key.is_valid() {
                return Err(KeyStoreError::InvalidKey(index));
            }
            if keys[..i].iter().any(|k| k.id() == key.id()) {
                return Err(KeyStoreError::DuplicateKey(index));
            }
            // At most MAX_TRUSTED_KEYS keys, checked above.
            let _ = out.push(*key);
        }
        Ok(Self { keys: out, fleet, epoch, threshold, policy })
    }

    /// Reads a key sector: `Ok(None)` if it is erased (no keys), the keys if
    /// it holds a valid store, and the first defect otherwise. Bytes after
    /// the store (the rest of the sector) are ignored.
    pub fn read(sector: &[u8]) -> Result<Option<Self>, KeyStoreError> {
        let truncated = |needed| KeyStoreError::Truncated { needed, found: sector.len() };
        let Some(header) = sector.first_chunk::<HEADER_LEN>() else {
            if sector.len() >= 4 && sector[..4] == [0xFF; 4] {
                return Ok(None);
            }
            return Err(truncated(HEADER_LEN));
        };
        if header[..4] == [0xFF; 4] {
            return Ok(None);
        }
        if header[..4] != KEYS_MAGIC {
            return Err(KeyStoreError::BadMagic);
        }
        if header[4] != KEYS_VERSION {
            return Err(KeyStoreError::UnsupportedVersion(header[4]));
        }
        let count = usize::from(header[5]);
        if count == 0 || count > MAX_TRUSTED_KEYS {
            return Err(KeyStoreError::KeyCount(header[5]));
        }
        let end = HEADER_LEN + count * PUBLIC_KEY_LEN;
        let Some(crc) = sector.get(end..end + 4) else {
            return Err(truncated(end + 4));
        };
        if u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]) != CRC32.checksum(&sector[..end]) {
            return Err(KeyStoreError::BadCrc);
        }
        if header[7] != 0 {
            return Err(KeyStoreError::Reserved);
        }
        let mut fleet = [0u8; FLEET_ID_LEN];
        fleet.copy_from_slice(&header[8..24]);
        let fleet = FleetId::from_bytes(fleet).ok_or(KeyStoreError::Fleet)?;
        let word =
            |at: usize| u32::from_le_bytes([header[at], header[at + 1], header[at + 2], header[at + 3]]);
        let policy = GainPolicy::new(word(28)).ok_or(KeyStoreError::MinTrials)?;
        let mut keys = [PublicKey([0; PUBLIC_KEY_LEN]); MAX_TRUSTED_KEYS];
        for (key, bytes) in keys.iter_mut().zip(sector[HEADER_LEN..end].chunks_exact(PUBLIC_KEY_LEN)) {
            key.0.copy_from_slice(bytes);
        }
        Self::new(&keys[..count], fleet, word(24), header[6], policy).map(Some)
    }

    /// Writes the store into `out`; returns its length.
    ///
    /// ```
    /// use flocktune_firmware::deploy::policy::GainPolicy;
    /// use flocktune_firmware::deploy::trust::{FleetId, PublicKey, TrustedKeys, MAX_KEY_STORE_LEN};
    /// // RFC 8032, section 7.1, test 1.
    /// let key = PublicKey([
    ///     0xd7, 0x5a, 0x98, 0x01, 0x82, 0xb1, 0x0a, 0xb7, 0xd5, 0x4b, 0xfe, 0xd3, 0xc9, 0x64, 0x07, 0x3a,
    ///     0x0e, 0xe1, 0x72, 0xf3, 0xda, 0xa6, 0x23, 0x25, 0xaf, 0x02, 0x1a, 0x68, 0xf7, 0x07, 0x51, 0x1a,
    /// ]);
    /// let fleet = FleetId::new("lab").unwrap();
    /// let keys = TrustedKeys::new(&[key], fleet, 1, 1, GainPolicy::DEFAULT).unwrap();
    /// let mut sector = [0xFF; 4096];
    /// let len = keys.write(&mut sector).unwrap();
    /// assert_eq!((len, &sector[..7]), (68, &b"FTKS\x02\x01\x01"[..]));
    /// assert_eq!(TrustedKeys::read(&sector), Ok(Some(keys)));
    /// assert_eq!(TrustedKeys::read(&[0xFF; 4096]), Ok(None));
    /// ```
    ///
    /// # Errors
    ///
    /// `Truncated` when `out` is shorter than the store.
    pub fn write(&self, out: &mut [u8]) -> Result<usize, KeyStoreError> {
        let end = HEADER_LEN + self.keys.len() * PUBLIC_KEY_LEN;
        if out.len() < end + 4 {
            return Err(KeyStoreError::Truncated { needed: end + 4, found: out.len() });
        }
        out[..4].copy_from_slice(&KEYS_MAGIC);
        out[4] = KEYS_VERSION;
        // At most MAX_TRUSTED_KEYS.
        out[5] = self.keys.len() as u8;
        out[6] = self.threshold;
        out[7] = 0;
        out[8..24].copy_from_slice(&self.fleet.to_bytes());
        out[24..28].copy_from_slice(&self.epoch.to_le_bytes());
        out[28..32].copy_from_slice(&self.policy.min_trials().to_le_bytes());
        for (bytes, key) in out[HEADER_LEN..end].chunks_exact_mut(PUBLIC_KEY_LEN).zip(&self.keys) {
            bytes.copy_from_slice(&key.0);
        }
        let crc = CRC32.checksum(&out[..end]);
        out[end..end + 4].copy_from_slice(&crc.to_le_bytes());
        Ok(end + 4)
    }

    /// The keys, in the store's order.
    pub fn keys(&self) -> &[PublicKey] {
        &self.keys
    }

    /// The trusted key with this id, if there is one.
    pub fn find(&self, id: KeyId) -> Option<&PublicKey> {
        self.keys.iter().find(|k| k.id() == id)
    }

    /// The fleet the keys are for.
    pub const fn fleet(&self) -> FleetId {
        self.fleet
    }

    /// The key set's epoch: a key set that replaces it must have a higher one.
    pub const fn epoch(&self) -> u32 {
        self.epoch
    }

    /// How many of these keys must sign a key set that replaces them.
    pub const fn threshold(&self) -> u8 {
        self.threshold
    }

    /// The policy gains are held to.
    pub const fn policy(&self) -> GainPolicy {
        self.policy
    }
}
