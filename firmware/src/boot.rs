//! The line a firmware image prints on its UART at boot, saying whether its
//! gain slot holds valid gains: written by the image, parsed by the host.
//!
//! ```text
//! flocktune-image: gains ok: <n> robots, <m>-D, scenario <name>
//! flocktune-image: no valid gains (<reason>); commanding zero acceleration
//! ```

use core::fmt;

const GAINS_OK: &str = "flocktune-image: gains ok: ";
const NO_GAINS: &str = "flocktune-image: no valid gains (";
const NO_GAINS_END: &str = "); commanding zero acceleration";

/// What a boot line says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BootLine<'a> {
    /// The slot holds a valid blob, tuned for `agents` robots in `dimension`-D on `scenario`.
    GainsOk {
        /// Flock size of the blob.
        agents: u32,
        /// Dimension of the blob.
        dimension: u8,
        /// Scenario name of the blob.
        scenario: &'a str,
    },
    /// The slot holds no valid blob; the robot commands zero acceleration.
    NoGains {
        /// Why the blob was refused, as the image's decoder put it.
        reason: &'a str,
    },
}

impl<'a> BootLine<'a> {
    /// Reads a boot line (without its line ending); `None` if it is not one.
    ///
    /// ```
    /// use flocktune_firmware::boot::BootLine;
    /// let line = "flocktune-image: gains ok: 45 robots, 2-D, scenario paper-free";
    /// assert_eq!(
    ///     BootLine::parse(line),
    ///     Some(BootLine::GainsOk { agents: 45, dimension: 2, scenario: "paper-free" })
    /// );
    /// assert_eq!(BootLine::parse(&BootLine::GainsOk { agents: 45, dimension: 2, scenario: "paper-free" }
    ///     .to_string()), BootLine::parse(line));
    /// assert_eq!(BootLine::parse("hello"), None);
    /// ```
    pub fn parse(line: &'a str) -> Option<Self> {
        if let Some(rest) = line.strip_prefix(GAINS_OK) {
            let (agents, rest) = rest.split_once(" robots, ")?;
            let (dimension, scenario) = rest.split_once("-D, scenario ")?;
            return Some(Self::GainsOk {
                agents: agents.parse().ok()?,
                dimension: dimension.parse().ok()?,
                scenario,
            });
        }
        let reason = line.strip_prefix(NO_GAINS)?.strip_suffix(NO_GAINS_END)?;
        Some(Self::NoGains { reason })
    }
}

impl fmt::Display for BootLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::GainsOk { agents, dimension, scenario } => {
                write!(f, "{GAINS_OK}{agents} robots, {dimension}-D, scenario {scenario}")
            }
            Self::NoGains { reason } => write!(f, "{NO_GAINS}{reason}{NO_GAINS_END}"),
        }
    }
}

/// The boot line of an image whose blob was refused for `reason`, written
/// without an intermediate buffer (the reason is any `Display`).
pub struct NoGainsLine<E>(pub E);

impl<E: fmt::Display> fmt::Display for NoGainsLine<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{NO_GAINS}{}{NO_GAINS_END}", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refusal_reads_back_with_its_reason() {
        let mut line = heapless::String::<128>::new();
        fmt::write(&mut line, format_args!("{}", NoGainsLine("not a gain blob (bad magic)"))).unwrap();
        assert_eq!(
            line,
            "flocktune-image: no valid gains (not a gain blob (bad magic)); commanding zero acceleration"
        );
        assert_eq!(BootLine::parse(&line), Some(BootLine::NoGains { reason: "not a gain blob (bad magic)" }));
        assert_eq!(BootLine::parse("flocktune-image: gains ok: many robots, 2-D, scenario x"), None);
    }
}
