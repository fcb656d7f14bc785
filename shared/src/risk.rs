//! The bound a certificate puts on the risk of one run: the one-sided
//! Clopper-Pearson upper bound, at 95 % confidence, on the probability that
//! a run has a contact or an obstacle entry, given the trials a
//! verification ran and how many of them failed (`docs/equations.md`,
//! rule V4).
//!
//! With k failures in n independent trials, the bound is the p at which
//! P(X <= k | n, p) = 0.05 for X binomial (Clopper and Pearson, Biometrika
//! 1934): for k = 0 it is 1 - 0.05^(1/n), about 3 / n (the "rule of
//! three"); for k > 0 the regularized incomplete beta function
//! I_(1-p)(n - k, k + 1) = P(X <= k) is solved for p by bisection, the
//! function evaluated by its continued fraction (Numerical Recipes,
//! section 6.4). The bound is kept in parts per million, rounded up, so it
//! never says less than the exact one.
//!
//! The bound is a function of what a certificate records (its trials and
//! counts): it is computed where it is shown, by this one function on the
//! robot and on the host alike, rather than stored beside the counts it
//! could contradict.

use core::fmt;

/// The confidence of every bound, in percent.
pub const CONFIDENCE_PERCENT: u32 = 95;

/// 1 - confidence.
const ALPHA: f64 = 0.05;

/// ln(0.05).
const LN_ALPHA: f64 = -2.995_732_273_553_991;

/// One in a million: the bound's unit.
const PER_MILLION: f64 = 1e6;

/// An upper bound on a per-run probability, in parts per million (rounded
/// up), at [`CONFIDENCE_PERCENT`] confidence.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RiskBound {
    ppm: u32,
}

impl RiskBound {
    /// Certainty: every run may fail.
    pub const CERTAIN: Self = Self { ppm: 1_000_000 };

    /// The bound of `ppm` parts per million; `None` above a million.
    pub const fn from_ppm(ppm: u32) -> Option<Self> {
        if ppm <= 1_000_000 {
            Some(Self { ppm })
        } else {
            None
        }
    }

    /// The largest bound, in whole parts per million, that is at most the
    /// probability `p` in [0, 1] (a limit is rounded down, never up);
    /// `None` for anything else (NaN included).
    ///
    /// ```
    /// use flocktune_shared::risk::RiskBound;
    /// assert_eq!(RiskBound::at_most(0.005).unwrap().ppm(), 5_000);
    /// assert_eq!(RiskBound::at_most(0.0049801).unwrap().ppm(), 4_980);
    /// assert_eq!(RiskBound::at_most(1.5), None);
    /// ```
    pub fn at_most(p: f64) -> Option<Self> {
        if !(0.0..=1.0).contains(&p) {
            return None;
        }
        // The epsilon keeps 0.005 at 5,000 where p x 10^6 rounds below it.
        Self::from_ppm(libm::floor(p * PER_MILLION * (1.0 + 1e-12)).min(PER_MILLION) as u32)
    }

    /// The bound to a part per million, as a percentage: "0.4981 %".
    pub fn precise(self) -> Precise {
        Precise(self)
    }

    /// Parts per million.
    pub const fn ppm(self) -> u32 {
        self.ppm
    }

    /// The bound as a probability.
    pub fn probability(self) -> f64 {
        f64::from(self.ppm) / PER_MILLION
    }

    /// The one-sided Clopper-Pearson upper bound at 95 % on the per-run
    /// probability of failure after `failures` failing trials out of
    /// `trials` (rule V4); `None` for no trials or more failures than trials.
    ///
    /// ```
    /// use flocktune_shared::risk::RiskBound;
    /// // 100 clean trials bound the risk below 2.96 %; 600 below 0.5 %.
    /// assert_eq!(RiskBound::of(100, 0).unwrap().to_string(), "2.96 %");
    /// assert_eq!(RiskBound::of(600, 0).unwrap().to_string(), "0.50 %");
    /// assert_eq!(RiskBound::of(0, 0), None);
    /// ```
    pub fn of(trials: u32, failures: u32) -> Option<Self> {
        if trials == 0 || failures > trials {
            return None;
        }
        if failures == trials {
            return Some(Self::CERTAIN);
        }
        if failures == 0 {
            return Some(Self::clean(trials));
        }
        let p = upper_root(trials, failures);
        // Rounded up, with room for the last bits of the evaluation.
        let ppm = libm::ceil(p * PER_MILLION * (1.0 + 1e-9)).clamp(0.0, PER_MILLION);
        Some(Self { ppm: ppm as u32 })
    }

    /// [`RiskBound::of`] `trials` clean trials: 1 - 0.05^(1 / n), in `f32`
    /// (what a robot's boot line computes, with no code for the general
    /// case), rounded up with room for f32's error; certainty for none.
    ///
    /// ```
    /// use flocktune_shared::risk::RiskBound;
    /// assert_eq!(RiskBound::clean(100), RiskBound::of(100, 0).unwrap());
    /// assert_eq!(RiskBound::clean(600).ppm(), 4_981);
    /// ```
    pub fn clean(trials: u32) -> Self {
        if trials == 0 {
            return Self::CERTAIN;
        }
        // f32 keeps 24 bits of the count: the bound, not the count, matters.
        #[allow(clippy::cast_precision_loss)]
        let x = LN_ALPHA as f32 / trials as f32;
        let p = -libm::expm1f(x);
        let ppm = libm::ceilf(p * 1e6 * (1.0 + 1e-6)).clamp(0.0, 1e6);
        Self { ppm: ppm as u32 }
    }
}

/// The p in (k / n, 1) at which P(X <= k | n, p) = [`ALPHA`], for 0 < k < n,
/// by bisection (P falls as p grows), to 2^-50.
fn upper_root(n: u32, k: u32) -> f64 {
    let (mut lo, mut hi) = (f64::from(k) / f64::from(n), 1.0);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        // A NaN is no evidence the bound is lower: it moves the bound up.
        let cdf = binomial_cdf(n, k, mid);
        if cdf > ALPHA || cdf.is_nan() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// P(X <= k) for X binomial(n, p), 0 <= k < n, 0 < p < 1: the regularized
/// incomplete beta function I_(1-p)(n - k, k + 1) (1 for k >= n).
fn binomial_cdf(n: u32, k: u32, p: f64) -> f64 {
    if k >= n {
        return 1.0;
    }
    incomplete_beta(f64::from(n - k), f64::from(k) + 1.0, 1.0 - p)
}

/// The regularized incomplete beta function I_x(a, b), a, b > 0, x in
/// [0, 1], from its continued fraction (on whichever side converges).
fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front =
        libm::lgamma(a + b) - libm::lgamma(a) - libm::lgamma(b) + a * libm::log(x) + b * libm::log1p(-x);
    let front = libm::exp(ln_front);
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(a, b, x) / a
    } else {
        1.0 - front * beta_fraction(b, a, 1.0 - x) / b
    }
}

/// The continued fraction of the incomplete beta function, by the modified
/// Lentz method.
fn beta_fraction(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    const EPS: f64 = 1e-15;
    let not_tiny = |v: f64| if v.abs() < TINY { TINY } else { v };
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / not_tiny(1.0 - qab * x / qap);
    let mut h = d;
    for m in 1..=10_000 {
        let m = f64::from(m);
        let m2 = 2.0 * m;
        let even = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 / not_tiny(1.0 + even * d);
        c = not_tiny(1.0 + even / c);
        h *= d * c;
        let odd = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 / not_tiny(1.0 + odd * d);
        c = not_tiny(1.0 + odd / c);
        let step = d * c;
        h *= step;
        if (step - 1.0).abs() < EPS {
            break;
        }
    }
    h
}

/// A bound shown to the part per million ([`RiskBound::precise`]).
#[derive(Clone, Copy, Debug)]
pub struct Precise(RiskBound);

impl fmt::Display for Precise {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ppm = self.0.ppm;
        write!(f, "{}.", ppm / 10_000)?;
        let frac = ppm % 10_000;
        for digit in [1_000, 100, 10] {
            if frac < digit {
                f.write_str("0")?;
            }
        }
        write!(f, "{frac} %")
    }
}

/// Percent with two decimals, rounded up: "2.96 %".
impl fmt::Display for RiskBound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write_percent(f)
    }
}

impl RiskBound {
    /// Writes what [`Display`](fmt::Display) writes: the percentage, rounded
    /// up to hundredths ("2.96 %"), in digits written directly
    /// ([`crate::digits`]: a robot's boot line writes it).
    pub fn write_percent(&self, out: &mut impl fmt::Write) -> fmt::Result {
        let hundredths = self.ppm.div_ceil(100);
        crate::digits::write_decimal(out, hundredths / 100)?;
        out.write_str(".")?;
        let frac = hundredths % 100;
        if frac < 10 {
            out.write_str("0")?;
        }
        crate::digits::write_decimal(out, frac)?;
        out.write_str(" %")
    }

    /// Reads what [`Display`](fmt::Display) writes ("2.96 %"), as the
    /// hundredths of a percent it shows; `None` for anything else.
    ///
    /// ```
    /// use flocktune_shared::risk::RiskBound;
    /// assert_eq!(RiskBound::parse_percent("2.96 %").unwrap().ppm(), 29_600);
    /// assert_eq!(RiskBound::parse_percent("2.9 %"), None);
    /// ```
    pub fn parse_percent(text: &str) -> Option<Self> {
        let (whole, frac) = text.strip_suffix(" %")?.split_once('.')?;
        let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
        if !digits(whole) || frac.len() != 2 || !digits(frac) || whole.len() > 3 {
            return None;
        }
        let hundredths = whole.parse::<u32>().ok()? * 100 + frac.parse::<u32>().ok()?;
        Self::from_ppm(hundredths.checked_mul(100)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// P(X <= k) by summing the binomial terms (small n only).
    fn cdf_by_sum(n: u32, k: u32, p: f64) -> f64 {
        let mut term = libm::pow(1.0 - p, f64::from(n));
        let mut sum = term;
        for i in 0..k {
            term *= f64::from(n - i) / f64::from(i + 1) * p / (1.0 - p);
            sum += term;
        }
        sum
    }

    #[test]
    fn the_cdf_is_the_sum_of_the_binomial_terms() {
        for n in [1u32, 2, 5, 10, 37, 100, 300] {
            for k in 0..n.min(40) {
                for p in [0.001, 0.01, 0.1, 0.3, 0.5, 0.77, 0.99] {
                    let (a, b) = (binomial_cdf(n, k, p), cdf_by_sum(n, k, p));
                    assert!((a - b).abs() < 1e-10, "n {n} k {k} p {p}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn each_bound_is_the_smallest_p_at_which_k_failures_are_unlikely() {
        for n in [1u32, 3, 10, 50, 100, 600, 1000] {
            for k in 0..n {
                let bound = RiskBound::of(n, k).unwrap();
                let p = bound.probability();
                // At the bound, k or fewer failures have probability <= 5 %;
                // a part per million below it (above the exact root, which
                // it rounds up by less than that), more than 5 %.
                assert!(binomial_cdf(n, k, p.min(1.0 - 1e-12)) <= ALPHA + 1e-12, "n {n} k {k}: {p}");
                let below = p - 2e-6;
                if below > f64::from(k) / f64::from(n) {
                    assert!(binomial_cdf(n, k, below) > ALPHA, "n {n} k {k}: {p} is not tight");
                }
            }
        }
    }

    #[test]
    fn bounds_agree_with_published_values() {
        // One-sided 95 % Clopper-Pearson upper limits (tables of the exact
        // binomial interval; 0.05^(1/n) for k = 0).
        let cases = [(10, 0, 0.2589), (10, 1, 0.3942), (20, 2, 0.2826), (100, 1, 0.0466), (100, 0, 0.0295)];
        for (n, k, want) in cases {
            let got = RiskBound::of(n, k).unwrap().probability();
            assert!((got - want).abs() < 6e-5, "n {n} k {k}: {got} vs {want}");
        }
        assert_eq!(RiskBound::of(5, 5), Some(RiskBound::CERTAIN));
        assert_eq!(RiskBound::of(5, 6), None);
        assert_eq!(RiskBound::of(1_000_000, 0).unwrap().ppm(), 3);
    }

    #[test]
    fn more_trials_lower_the_bound_and_more_failures_raise_it() {
        let mut last = RiskBound::CERTAIN;
        for n in (1..2000).step_by(7) {
            let b = RiskBound::of(n, 0).unwrap();
            assert!(b <= last);
            last = b;
            if n > 3 {
                assert!(RiskBound::of(n, 1).unwrap() > b && RiskBound::of(n, 2) > RiskBound::of(n, 1));
            }
        }
    }

    #[test]
    fn the_shown_percent_reads_back_and_never_understates() {
        /// What `Display` writes, without an allocator.
        fn text(shown: impl fmt::Display) -> heapless::String<32> {
            let mut out = heapless::String::new();
            fmt::write(&mut out, format_args!("{shown}")).unwrap();
            out
        }
        for ppm in [0u32, 1, 99, 100, 101, 4_981, 29_514, 999_999, 1_000_000] {
            let b = RiskBound::from_ppm(ppm).unwrap();
            let shown = RiskBound::parse_percent(&text(b)).unwrap();
            assert!(shown >= b && shown.ppm() - b.ppm() < 100, "{ppm}: {b}");
        }
        assert_eq!(text(RiskBound::CERTAIN), "100.00 %");
        assert_eq!(text(RiskBound::clean(600).precise()), "0.4981 %");
        assert_eq!(text(RiskBound::from_ppm(7).unwrap().precise()), "0.0007 %");
        assert_eq!(text(RiskBound::CERTAIN.precise()), "100.0000 %");
    }
}
