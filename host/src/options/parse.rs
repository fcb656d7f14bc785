//! The parsers that bound every count a user gives: clap reports a value
//! out of range with the allowed range, before anything runs.

use clap::builder::TypedValueParser;
use clap::error::ErrorKind;
use clap::{Arg, Command};
use std::ffi::OsStr;
use std::marker::PhantomData;

/// Parses a whole number between `lo` and `hi` into `T`; anything else
/// (negative, too large for any integer type, not a number) is refused
/// with the allowed range (with `allow_negative_numbers`, "-5" reaches it).
#[derive(Clone, Copy)]
pub struct Count<T> {
    lo: i64,
    hi: i64,
    _t: PhantomData<T>,
}

/// A count between `lo` and `hi`.
pub fn count<T>(lo: i64, hi: i64) -> Count<T> {
    Count { lo, hi, _t: PhantomData }
}

/// A seed: any 64-bit unsigned integer (a blob's twin writes those TOML's
/// integers cannot hold as strings), so a certificate's recorded seed can
/// be given back to `verify --seed`.
#[derive(Clone, Copy)]
pub struct Seed;

/// A seed, 0 to 2^64 - 1.
pub fn seed() -> Seed {
    Seed
}

impl TypedValueParser for Seed {
    type Value = u64;

    fn parse_ref(&self, cmd: &Command, arg: Option<&Arg>, value: &OsStr) -> Result<u64, clap::Error> {
        let text = value.to_string_lossy();
        text.trim().parse::<u64>().map_err(|_| {
            let name = arg.map_or_else(|| "the value".to_owned(), |a| format!("'{a}'"));
            clap::Error::raw(
                ErrorKind::ValueValidation,
                format!(
                    "invalid value '{text}' for {name}: a seed is a whole number from 0 to {}\n",
                    u64::MAX
                ),
            )
            .with_cmd(cmd)
        })
    }
}

impl<T: TryFrom<i64> + Clone + Send + Sync + 'static> TypedValueParser for Count<T> {
    type Value = T;

    fn parse_ref(&self, cmd: &Command, arg: Option<&Arg>, value: &OsStr) -> Result<T, clap::Error> {
        let text = value.to_string_lossy();
        let name = arg.map_or_else(|| "the value".to_owned(), |a| format!("'{a}'"));
        let range = format!("{}..={}", self.lo, self.hi);
        let digits = text.strip_prefix('-').unwrap_or(&text);
        let message = match text.trim().parse::<i64>() {
            Ok(v) if (self.lo..=self.hi).contains(&v) => {
                return T::try_from(v)
                    .map_err(|_| clap::Error::raw(ErrorKind::ValueValidation, "out of range\n"));
            }
            Ok(v) => format!("{v} is not in {range}"),
            Err(_) if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) => {
                format!("{text} is not in {range}")
            }
            Err(_) => format!("`{text}` is not a whole number"),
        };
        let mut err = clap::Error::raw(
            ErrorKind::ValueValidation,
            format!("invalid value '{text}' for {name}: {message}\n"),
        );
        err = err.with_cmd(cmd);
        Err(err)
    }
}

/// A risk bound for `--max-risk`: a probability in (0, 1] ("0.005") or a
/// percentage in (0, 100] ("0.5%").
pub fn risk(text: &str) -> Result<flocktune_shared::risk::RiskBound, String> {
    let t = text.trim();
    let (number, scale) = match t.strip_suffix('%') {
        Some(n) => (n.trim(), 0.01),
        None => (t, 1.0),
    };
    let bad = || {
        format!("'{text}' is no risk: a probability in (0, 1] such as 0.005, or a percentage such as 0.5%")
    };
    let p = number.parse::<f64>().map_err(|_| bad())? * scale;
    if !(p > 0.0 && p <= 1.0) {
        return Err(bad());
    }
    match flocktune_shared::risk::RiskBound::at_most(p) {
        Some(b) if b.ppm() > 0 => Ok(b),
        Some(_) => Err(format!(
            "'{text}' is below one part per million (0.0001 %), the finest a risk bound is given to"
        )),
        None => Err(bad()),
    }
}

#[cfg(test)]
mod risk_tests {
    #[test]
    fn a_risk_is_a_probability_or_a_percentage() {
        assert_eq!(super::risk("0.005").unwrap().ppm(), 5_000);
        assert_eq!(super::risk("0.5%").unwrap().ppm(), 5_000);
        assert_eq!(super::risk(" 3 %").unwrap().ppm(), 30_000);
        for bad in ["0", "-0.1", "1.5", "150%", "NaN", "inf", "", "half"] {
            assert!(super::risk(bad).unwrap_err().contains("is no risk"), "{bad}");
        }
        // A limit is rounded down, and one finer than the resolution refused.
        assert_eq!(super::risk("0.0049801").unwrap().ppm(), 4_980);
        assert!(super::risk("1e-7").unwrap_err().contains("below one part per million"));
    }
}
