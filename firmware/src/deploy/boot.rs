//! The line a firmware image prints on its UART at boot, saying whether its
//! gain slot holds valid gains and how they were verified: written by the
//! image, parsed by the host.
//!
//! ```text
//! flocktune-image: gains ok: <n> robots, <m>-D, scenario <name>, certified, risk per run at most <p> % (95 % confidence)
//! flocktune-image: gains ok: <n> robots, <m>-D, safety filter on, scenario <name>, certified, risk per run at most <p> % (95 % confidence)
//! flocktune-image: gains ok: <n> robots, <m>-D, safety filter on, scenario <name>, certified, also on <name>, risk per run at most <p> % (95 % confidence)
//! flocktune-image: gains ok: <n> robots, <m>-D, scenario <name>, UNVERIFIED gains (<reason>)
//! flocktune-image: gains ok: <n> robots, <m>-D, scenario <name>, UNSAFE gains (certificate records contacts or obstacle entries)
//! flocktune-image: no valid gains (<reason>); commanding zero acceleration
//! ```
//!
//! The verification is the image's certificate policy's verdict
//! (`deploy::policy`): `certified` only for a certificate bound to the
//! gains that the policy accepts; the reason an unverified blob's is not
//! ([`Uncertified::reason`](flocktune_shared::verdict::Uncertified::reason)).
//! Certified gains' line names the other scenario their certificate
//! covers, if any (`also on`), and gives the bound it puts on the
//! probability of a contact or obstacle entry in one run on any scenario
//! it covers (rule V4, [`RiskBound`]), rounded up to a hundredth of a
//! percent.
//! A signed blob's line ends with who signed it: `, signed by key <id>,
//! sequence <n>` when one of the image's trusted keys verified it, or
//! `, signed by key <id> (not checked), sequence <n>` where no key
//! checked it; a plain blob's line ends as above.
//!
//! Valid gains are run whatever their verification: refusing unverified or
//! unsafe gains is the policy `flocktune flash` applies, which
//! `--allow-unverified` overrides, and the boot line says so where it was
//! overridden.

use core::fmt;

use crate::deploy::blob::{ValidBlob, VerificationState};
use crate::deploy::policy::GainPolicy;
use crate::deploy::trust::{KeyId, Signer};
use flocktune_shared::digits::{write_decimal, write_hex};
use flocktune_shared::risk::RiskBound;

/// What every boot line begins with: the program that printed it.
pub const SOURCE: &str = "flocktune-image: ";
// Each line's opening, the source first.
const GAINS_OK: &str = "flocktune-image: gains ok: ";
const _: () = assert!(starts_with_source(GAINS_OK) && starts_with_source(NO_GAINS));
const NO_GAINS: &str = "flocktune-image: no valid gains (";
const NO_GAINS_END: &str = "); commanding zero acceleration";

/// Whether `line` begins with [`SOURCE`] (at compile time).
const fn starts_with_source(line: &str) -> bool {
    let (line, source) = (line.as_bytes(), SOURCE.as_bytes());
    if line.len() < source.len() {
        return false;
    }
    let mut i = 0;
    while i < source.len() {
        if line[i] != source[i] {
            return false;
        }
        i += 1;
    }
    true
}
const FILTER_ON: &str = "safety filter on, ";
const CERTIFIED: &str = ", certified";
const ALSO_ON: &str = ", also on ";
const RISK: &str = ", risk per run at most ";
const RISK_END: &str = " (95 % confidence)";
const UNVERIFIED: &str = ", UNVERIFIED gains (";
const UNSAFE: &str = ", UNSAFE gains (certificate records contacts or obstacle entries)";
const SIGNED: &str = ", signed by key ";
const UNCHECKED: &str = " (not checked)";
const SEQUENCE: &str = ", sequence ";

/// The marker an image that runs the safety filter carries in its
/// read-only data: `flocktune flash` looks for it before writing a blob
/// that asks for the filter, which an image without it would ignore.
pub const SAFETY_FILTER_MARK: [u8; 39] = *b"flocktune-image: runs the safety filter";

/// The marker an image that takes the accelerations neighbours send
/// (rule S15; the firmware's `sent-accelerations` feature) carries:
/// `flocktune flash`, `update` and `hil` refuse gains that count on them
/// for an image without it, which would brake as if none were sent.
pub const SENT_ACCELERATIONS_MARK: [u8; 41] = *b"flocktune-image: takes sent accelerations";

/// The marker an image built for 2-D flocks alone carries (without the
/// firmware's `spatial` feature): `flocktune flash` refuses 3-D gains for it.
pub const PLANAR_ONLY_MARK: [u8; 39] = *b"flocktune-image: serves 2-D flocks only";

/// The marker an image built for 3-D flocks alone carries (without the
/// firmware's `planar` feature): `flocktune flash` refuses 2-D gains for it.
pub const SPATIAL_ONLY_MARK: [u8; 39] = *b"flocktune-image: serves 3-D flocks only";

/// The prefix of the marker every image carries in its read-only data,
/// followed by the fewest trials (u32 little-endian) of the certificate
/// policy it is built with ([`policy_mark`]): `flocktune flash` reads it
/// to hold gains to the image's own policy, and refuses an image without
/// it (built before images read this format of blobs and key stores).
pub const POLICY_MARK: [u8; 44] = *b"flocktune-image: certificate policy, trials:";

/// Bytes of the marker [`policy_mark`] writes.
pub const POLICY_MARK_LEN: usize = POLICY_MARK.len() + 4;

/// The marker of an image whose built-in policy is `policy`.
pub const fn policy_mark(policy: GainPolicy) -> [u8; POLICY_MARK_LEN] {
    let mut out = [0u8; POLICY_MARK_LEN];
    let mut i = 0;
    while i < POLICY_MARK.len() {
        out[i] = POLICY_MARK[i];
        i += 1;
    }
    let trials = policy.min_trials().to_le_bytes();
    let mut k = 0;
    while k < 4 {
        out[POLICY_MARK.len() + k] = trials[k];
        k += 1;
    }
    out
}

/// The prefix of the marker every image carries of the gain blob format
/// versions it reads, followed by the oldest and the newest (each u16
/// little-endian; [`blob_versions_mark`]): `flocktune flash` refuses a blob
/// of a version the image does not read (one older than 6 for an image
/// built without `legacy-blobs`, 7 for one built before it).
pub const BLOB_VERSIONS_MARK: [u8; 42] = *b"flocktune-image: reads gain blob versions:";

/// Bytes of the marker [`blob_versions_mark`] writes.
pub const BLOB_VERSIONS_MARK_LEN: usize = BLOB_VERSIONS_MARK.len() + 4;

/// The marker of the blob versions this build reads
/// ([`blob::MIN_VERSION`](super::blob::MIN_VERSION) to
/// [`blob::VERSION`](super::blob::VERSION)).
pub const fn blob_versions_mark() -> [u8; BLOB_VERSIONS_MARK_LEN] {
    let mut out = [0u8; BLOB_VERSIONS_MARK_LEN];
    let mut i = 0;
    while i < BLOB_VERSIONS_MARK.len() {
        out[i] = BLOB_VERSIONS_MARK[i];
        i += 1;
    }
    let (oldest, newest) = (super::blob::MIN_VERSION.to_le_bytes(), super::blob::VERSION.to_le_bytes());
    let at = BLOB_VERSIONS_MARK.len();
    out[at] = oldest[0];
    out[at + 1] = oldest[1];
    out[at + 2] = newest[0];
    out[at + 3] = newest[1];
    out
}

/// What a boot line says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BootLine<'a> {
    /// The slot holds a valid blob, tuned for `agents` robots in
    /// `dimension`-D on `scenario`, verified as `verification` says.
    GainsOk {
        /// Flock size of the blob.
        agents: u32,
        /// Dimension of the blob.
        dimension: u8,
        /// Whether the blob asks for the on-board safety filter, which then
        /// filters every command.
        safety_filter: bool,
        /// Scenario name of the blob.
        scenario: &'a str,
        /// Whether the image's policy finds the gains certified, unsafe or unverified.
        verification: VerificationState,
        /// The other scenario the certificate covers, for certified gains
        /// whose certificate covers one beyond `scenario`.
        also_on: Option<&'a str>,
        /// Why they are unverified (empty otherwise).
        reason: &'a str,
        /// The certificate's risk bound, for certified gains (rule V4).
        risk: Option<RiskBound>,
        /// Who signed the blob, and whether the image checked it.
        signer: Signer,
    },
    /// The slot holds no valid blob; the robot commands zero acceleration.
    NoGains {
        /// Why the blob was refused, as the image's decoder put it.
        reason: &'a str,
    },
}

impl<'a> BootLine<'a> {
    /// The line of an image running `blob`, signed by `signer`, under
    /// `policy`: its verification is the policy's verdict.
    pub fn running(blob: &'a ValidBlob, signer: Signer, policy: &GainPolicy) -> Self {
        let r = blob.record();
        let verdict = policy.judge(blob);
        let reason = match &verdict {
            Err(why) if !why.is_unsafe() => why.reason(),
            _ => "",
        };
        let risk = verdict.as_ref().ok().and_then(|c| c.clean_risk_bound());
        let also_on = verdict.as_ref().ok().and_then(|c| c.scenarios.get(1)).map(|s| s.scenario.as_str());
        Self::GainsOk {
            agents: r.agents,
            dimension: r.dimension,
            safety_filter: blob.record().safety.is_some(),
            scenario: &r.scenario,
            verification: VerificationState::of(&verdict),
            also_on,
            reason,
            risk,
            signer,
        }
    }

    /// Reads a boot line (without its line ending); `None` if it is not one.
    ///
    /// ```
    /// use flocktune_firmware::deploy::blob::VerificationState;
    /// use flocktune_firmware::deploy::boot::BootLine;
    /// use flocktune_firmware::deploy::trust::Signer;
    /// let line = "flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free, UNVERIFIED gains (no certificate)";
    /// let ok = BootLine::GainsOk {
    ///     agents: 45,
    ///     dimension: 2,
    ///     safety_filter: false,
    ///     scenario: "paper-free",
    ///     verification: VerificationState::Unverified,
    ///     also_on: None,
    ///     reason: "no certificate",
    ///     risk: None,
    ///     signer: Signer::Unsigned,
    /// };
    /// assert_eq!(BootLine::parse(line), Some(ok));
    /// assert_eq!(ok.to_string(), line);
    /// assert_eq!(BootLine::parse("hello"), None);
    /// ```
    pub fn parse(line: &'a str) -> Option<Self> {
        if let Some(rest) = line.strip_prefix(GAINS_OK) {
            // The signer is last, and what follows its marker is a key id,
            // words of this firmware's and digits: if the last marker is not
            // followed by them, it is part of an unsigned blob's scenario name.
            let signed = rest.rsplit_once(SIGNED).and_then(|(rest, s)| Some((rest, parse_signer(s)?)));
            let (rest, signer) = signed.unwrap_or((rest, Signer::Unsigned));
            let (agents, rest) = rest.split_once(" robots, ")?;
            // The dimension is digits, so the first "-D, " ends it.
            let (dimension, rest) = rest.split_once("-D, ")?;
            let (safety_filter, rest) = match rest.strip_prefix(FILTER_ON) {
                Some(rest) => (true, rest),
                None => (false, rest),
            };
            let rest = rest.strip_prefix("scenario ")?;
            // The state is at the end, so a scenario name holding one of
            // the endings still reads back as itself.
            // Certified on one scenario when the state ends it; else a
            // second scenario follows the last ", certified, also on " (a
            // second name ending in ", certified" reads back as part of
            // the first).
            let certified = |s: &'a str| -> Option<(&'a str, Option<&'a str>)> {
                if let Some(one) = s.strip_suffix(CERTIFIED) {
                    return Some((one, None));
                }
                let (s, also) = s.rsplit_once(ALSO_ON)?;
                Some((s.strip_suffix(CERTIFIED)?, Some(also)))
            };
            let certified_at_risk = rest.strip_suffix(RISK_END).and_then(|r| {
                let (s, bound) = r.rsplit_once(RISK)?;
                Some((certified(s)?, RiskBound::parse_percent(bound)?))
            });
            let (scenario, verification, also_on, reason, risk) =
                if let Some(((s, also), bound)) = certified_at_risk {
                    (s, VerificationState::Certified, also, "", Some(bound))
                } else if let Some((s, also)) = certified(rest) {
                    (s, VerificationState::Certified, also, "", None)
                } else if let Some(s) = rest.strip_suffix(UNSAFE) {
                    (s, VerificationState::Unsafe, None, "", None)
                } else {
                    let (s, reason) = rest.strip_suffix(')')?.rsplit_once(UNVERIFIED)?;
                    (s, VerificationState::Unverified, None, reason, None)
                };
            return Some(Self::GainsOk {
                agents: agents.parse().ok()?,
                dimension: dimension.parse().ok()?,
                safety_filter,
                scenario,
                verification,
                also_on,
                reason,
                risk,
                signer,
            });
        }
        let reason = line.strip_prefix(NO_GAINS)?.strip_suffix(NO_GAINS_END)?;
        Some(Self::NoGains { reason })
    }
}

/// Reads what follows ", signed by key ": "<id>[ (not checked...)], sequence <n>".
fn parse_signer(signed: &str) -> Option<Signer> {
    let (key, sequence) = signed.split_once(SEQUENCE)?;
    let sequence = sequence.parse().ok()?;
    Some(match key.strip_suffix(UNCHECKED) {
        Some(key) => Signer::Unchecked { key: KeyId::parse(key)?, sequence },
        None => Signer::Verified { key: KeyId::parse(key)?, sequence },
    })
}

impl fmt::Display for BootLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write_to(f)
    }
}

impl BootLine<'_> {
    /// Writes the line (without its newline) to `out`, as `Display` does.
    /// Called directly, the compiler sees which line it is and leaves out
    /// the code for the others (a controller-only image never prints a
    /// signer). Strings are written with `write_str`, not `{}`: a `&str`
    /// argument would link `Formatter::pad` (1.5 KiB) into the image; and
    /// numbers as digits ([`flocktune_shared::digits`]), not with
    /// `core::fmt`'s integer formatting.
    pub fn write_to(&self, out: &mut impl fmt::Write) -> fmt::Result {
        match self {
            Self::GainsOk {
                agents,
                dimension,
                safety_filter,
                scenario,
                verification,
                also_on,
                reason,
                risk,
                signer,
            } => {
                out.write_str(GAINS_OK)?;
                write_decimal(out, *agents)?;
                out.write_str(" robots, ")?;
                write_decimal(out, u32::from(*dimension))?;
                out.write_str("-D, ")?;
                if *safety_filter {
                    out.write_str(FILTER_ON)?;
                }
                out.write_str("scenario ")?;
                out.write_str(scenario)?;
                match verification {
                    VerificationState::Certified => {
                        out.write_str(CERTIFIED)?;
                        if let Some(also) = also_on {
                            out.write_str(ALSO_ON)?;
                            out.write_str(also)?;
                        }
                        if let Some(risk) = risk {
                            out.write_str(RISK)?;
                            risk.write_percent(out)?;
                            out.write_str(RISK_END)?;
                        }
                    }
                    VerificationState::Unsafe => out.write_str(UNSAFE)?,
                    VerificationState::Unverified => {
                        out.write_str(UNVERIFIED)?;
                        out.write_str(reason)?;
                        out.write_str(")")?;
                    }
                }
                let (key, unchecked, sequence) = match signer {
                    Signer::Unsigned => return Ok(()),
                    Signer::Verified { key, sequence } => (key, "", sequence),
                    Signer::Unchecked { key, sequence } => (key, UNCHECKED, sequence),
                };
                out.write_str(SIGNED)?;
                write_hex(out, &key.0)?;
                out.write_str(unchecked)?;
                out.write_str(SEQUENCE)?;
                write_decimal(out, *sequence)
            }
            Self::NoGains { reason } => {
                out.write_str(NO_GAINS)?;
                out.write_str(reason)?;
                out.write_str(NO_GAINS_END)
            }
        }
    }
}

/// The boot line of an image whose blob was refused for `reason`, written
/// without an intermediate buffer (the reason is any `Display`).
pub struct NoGainsLine<E>(pub E);

impl<E: fmt::Display> fmt::Display for NoGainsLine<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(NO_GAINS)?;
        write!(f, "{}", self.0)?;
        f.write_str(NO_GAINS_END)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn written(line: &BootLine<'_>) -> heapless::String<256> {
        let mut s = heapless::String::new();
        fmt::write(&mut s, format_args!("{line}")).unwrap();
        s
    }

    #[test]
    fn a_refusal_reads_back_with_its_reason() {
        let mut line = heapless::String::<128>::new();
        fmt::write(&mut line, format_args!("{}", NoGainsLine("not a gain blob (bad magic)"))).unwrap();
        assert_eq!(
            line,
            "flocktune-image: no valid gains (not a gain blob (bad magic)); commanding zero acceleration"
        );
        assert_eq!(BootLine::parse(&line), Some(BootLine::NoGains { reason: "not a gain blob (bad magic)" }));
        assert_eq!(
            BootLine::parse("flocktune-image: gains ok: many robots, 2-D, scenario x, certified"),
            None
        );
    }

    #[test]
    fn each_verification_state_is_said_and_reads_back() {
        let expected = [
            (
                VerificationState::Certified,
                "flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free, certified",
            ),
            (
                VerificationState::Unverified,
                "flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free, UNVERIFIED gains (no certificate)",
            ),
            (
                VerificationState::Unsafe,
                "flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free, UNSAFE gains \
                 (certificate records contacts or obstacle entries)",
            ),
        ];
        for (verification, text) in expected {
            let reason = if verification == VerificationState::Unverified { "no certificate" } else { "" };
            let line = BootLine::GainsOk {
                agents: 45,
                dimension: 2,
                safety_filter: false,
                scenario: "paper-free",
                verification,
                also_on: None,
                reason,
                risk: None,
                signer: Signer::Unsigned,
            };
            assert_eq!(written(&line), text);
            assert_eq!(BootLine::parse(text), Some(line));
        }
        let filtered = BootLine::GainsOk {
            agents: 20,
            dimension: 3,
            safety_filter: true,
            scenario: "paper-obstacles",
            verification: VerificationState::Certified,
            also_on: None,
            reason: "",
            risk: None,
            signer: Signer::Unsigned,
        };
        let text = "flocktune-image: gains ok: 20 robots, 3-D, safety filter on, scenario paper-obstacles, certified";
        assert_eq!(written(&filtered), text);
        assert_eq!(BootLine::parse(text), Some(filtered));
        // A scenario named like the filter's words is still its name.
        let named = BootLine::GainsOk {
            agents: 20,
            dimension: 3,
            safety_filter: false,
            scenario: "safety filter on, x",
            verification: VerificationState::Certified,
            also_on: None,
            reason: "",
            risk: None,
            signer: Signer::Unsigned,
        };
        assert_eq!(BootLine::parse(&written(&named)), Some(named));
        // A scenario named like an ending is still read as the name it is.
        let tricky = BootLine::GainsOk {
            agents: 3,
            dimension: 3,
            safety_filter: true,
            scenario: "a, UNVERIFIED gains (x), certified",
            verification: VerificationState::Unsafe,
            also_on: None,
            reason: "",
            risk: None,
            signer: Signer::Unsigned,
        };
        assert_eq!(BootLine::parse(&written(&tricky)), Some(tricky));
        let reasoned = BootLine::GainsOk {
            agents: 3,
            dimension: 3,
            safety_filter: true,
            scenario: "a, UNVERIFIED gains (x), certified",
            verification: VerificationState::Unverified,
            also_on: None,
            reason: "the certificate does not match the gains",
            risk: None,
            signer: Signer::Unsigned,
        };
        assert_eq!(BootLine::parse(&written(&reasoned)), Some(reasoned));
        // Certified gains say the bound their certificate gives, which reads back.
        let bounded = BootLine::GainsOk {
            agents: 45,
            dimension: 2,
            safety_filter: true,
            scenario: "paper-free",
            verification: VerificationState::Certified,
            also_on: None,
            reason: "",
            risk: RiskBound::of(600, 0),
            signer: Signer::Unsigned,
        };
        let text =
            "flocktune-image: gains ok: 45 robots, 2-D, safety filter on, scenario paper-free, certified, \
                    risk per run at most 0.50 % (95 % confidence)";
        assert_eq!(written(&bounded), text);
        let read = BootLine::parse(text).unwrap();
        let BootLine::GainsOk { risk: Some(risk), .. } = read else { panic!("{read:?}") };
        assert!(risk >= RiskBound::of(600, 0).unwrap() && risk.ppm() == 5_000);
        // A certificate covering a second scenario names it, and it reads back.
        let covering = |scenario, also| BootLine::GainsOk {
            agents: 45,
            dimension: 2,
            safety_filter: true,
            scenario,
            verification: VerificationState::Certified,
            also_on: Some(also),
            reason: "",
            risk: RiskBound::at_most(0.005),
            signer: Signer::Unsigned,
        };
        let text =
            "flocktune-image: gains ok: 45 robots, 2-D, safety filter on, scenario paper-free, certified, \
                    also on paper-obstacles, risk per run at most 0.50 % (95 % confidence)";
        let two = covering("paper-free", "paper-obstacles");
        assert_eq!(written(&two), text);
        assert_eq!(BootLine::parse(text), Some(two));
        let tricky = covering("a, certified, also on b", "c");
        assert_eq!(BootLine::parse(&written(&tricky)), Some(tricky));
        // A first name holding the words, with no second, reads back as itself.
        let one = BootLine::GainsOk {
            agents: 45,
            dimension: 2,
            safety_filter: true,
            scenario: "a, certified, also on b",
            verification: VerificationState::Certified,
            also_on: None,
            reason: "",
            risk: RiskBound::at_most(0.005),
            signer: Signer::Unsigned,
        };
        assert_eq!(BootLine::parse(&written(&one)), Some(one));
        // A line without a verification state is not a boot line of this firmware.
        assert_eq!(BootLine::parse("flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free"), None);
    }

    #[test]
    fn a_signed_blobs_line_names_its_key_and_sequence_and_reads_back() {
        let key = KeyId([0xd7, 0x5a, 0x98, 0x01, 0x82, 0xb1, 0x0a, 0xb7]);
        let line = |signer| BootLine::GainsOk {
            agents: 45,
            dimension: 2,
            safety_filter: false,
            scenario: "paper-free, signed by key 0000000000000000, sequence 1",
            verification: VerificationState::Certified,
            also_on: None,
            reason: "",
            risk: None,
            signer,
        };
        let verified = line(Signer::Verified { key, sequence: 7 });
        assert_eq!(
            written(&verified),
            "flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free, signed by key 0000000000000000, \
             sequence 1, certified, signed by key d75a980182b10ab7, sequence 7"
        );
        assert_eq!(BootLine::parse(&written(&verified)), Some(verified));
        let unchecked = line(Signer::Unchecked { key, sequence: 4_000_000_000 });
        assert!(written(&unchecked)
            .ends_with(", certified, signed by key d75a980182b10ab7 (not checked), sequence 4000000000"));
        assert_eq!(BootLine::parse(&written(&unchecked)), Some(unchecked));
        // An unsigned blob's scenario may be named like a signer.
        let unsigned = line(Signer::Unsigned);
        assert_eq!(BootLine::parse(&written(&unsigned)), Some(unsigned));
        // A signer that is not one is no boot line of this firmware.
        let bad =
            "flocktune-image: gains ok: 45 robots, 2-D, scenario x, certified, signed by key xyz, sequence 7";
        assert_eq!(BootLine::parse(bad), None);
    }
}
