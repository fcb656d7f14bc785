//! Whether a real robot fits a scenario's scale: the robot's measured
//! figures, in SI units, mapped onto flocktune's period, robot and
//! disturbance models, and each condition the scale needs checked (rules
//! K1 to K6 of `docs/robot-model.md`; the guide is `docs/robot-board.md`,
//! "From your robot to the parameters").
//!
//! One unit of length is the spacing the robots are to keep divided by the
//! scenario's lattice distance d, so the scenario's geometry (its d, r,
//! obstacles and target path) is kept and the robot is scaled into it;
//! time stays in seconds.

use crate::limits::MAX_ROBOT_FIGURE;
use crate::sim::target::target_velocity;
use crate::sim::Integrator;
use crate::stability;
use flocktune_shared::robot::{Disturbance, DisturbanceError, RobotError, RobotModel};
use flocktune_shared::scenario::{dt_in_range, Scenario, MAX_DT, MIN_DT};
use flocktune_shared::Gains;
use serde::Serialize;

/// A robot's figures as measured, in SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RobotFigures {
    /// The control rate, Hz: one command per period.
    pub rate_hz: f64,
    /// Body radius, m.
    pub radius_m: f64,
    /// The spacing the robots are to keep, centre to centre, m.
    pub spacing_m: f64,
    /// Top speed, m/s, if the robot has one.
    pub max_speed_m_s: Option<f64>,
    /// Largest acceleration, m/s^2, if limited.
    pub max_accel_m_s2: Option<f64>,
    /// The actuators' time constant (63 % of a step), s, if they lag.
    pub lag_s: Option<f64>,
    /// Standard deviation of the sensed positions' noise per coordinate, m.
    pub position_noise_m: f64,
    /// Standard deviation of the sensed velocities' noise per coordinate, m/s.
    pub velocity_noise_m_s: f64,
    /// Time from sensing to actuation, s.
    pub latency_s: f64,
    /// Share of neighbours' messages lost per period, 0 to 1.
    pub loss: f64,
}

/// A figure no robot has, or one flocktune's models cannot hold once scaled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FitError {
    /// The control rate is not a positive finite number of hertz.
    Rate,
    /// The radius is not a positive finite length.
    Radius,
    /// The spacing is not a positive finite length.
    Spacing,
    /// The top speed is not a positive finite speed.
    MaxSpeed,
    /// The acceleration limit is not a positive finite acceleration.
    MaxAccel,
    /// The lag is not a positive finite time.
    Lag,
    /// A noise is negative or not finite.
    Noise,
    /// The latency is negative or not finite.
    Latency,
    /// The latency is more periods than the disturbance model's largest delay.
    LatencyTooLong,
    /// The loss is not a share from 0 to 1.
    Loss,
    /// The robot, scaled, is outside the robot model's bounds.
    Robot(RobotError),
    /// The disturbances, scaled, are outside the disturbance model's bounds.
    Disturbance(DisturbanceError),
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Rate => write!(
                f,
                "the control rate must be a number of hertz whose period is from {MIN_DT} to {MAX_DT} s"
            ),
            Self::Radius => {
                write!(f, "the radius must be a number of metres above 0, at most {MAX_ROBOT_FIGURE}")
            }
            Self::Spacing => {
                write!(f, "the spacing must be a number of metres above 0, at most {MAX_ROBOT_FIGURE}")
            }
            Self::MaxSpeed => {
                write!(f, "the top speed must be a number of m/s above 0, at most {MAX_ROBOT_FIGURE}")
            }
            Self::MaxAccel => {
                write!(
                    f,
                    "the acceleration limit must be a number of m/s^2 above 0, at most {MAX_ROBOT_FIGURE}"
                )
            }
            Self::Lag => {
                write!(f, "the actuator lag must be a number of seconds above 0, at most {MAX_ROBOT_FIGURE}")
            }
            Self::Noise => {
                write!(f, "a noise's standard deviation must be a number from 0 to {MAX_ROBOT_FIGURE}")
            }
            Self::Latency => {
                write!(f, "the latency must be a number of seconds from 0 to {MAX_ROBOT_FIGURE}")
            }
            Self::LatencyTooLong => {
                write!(f, "the latency must be at most {} control periods", Disturbance::MAX_DELAY)
            }
            Self::Loss => f.write_str("the loss must be a share from 0 to 1"),
            Self::Robot(e) => write!(f, "scaled to the scenario's units, {e}"),
            Self::Disturbance(e) => write!(f, "scaled to the scenario's units, {e}"),
        }
    }
}

impl std::error::Error for FitError {}

/// The robot in flocktune's units: what `simulate`, `optimize` and
/// `verify` take.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Mapping {
    /// Metres one unit of length stands for.
    pub unit_m: f64,
    /// The controller period, s.
    pub dt: f64,
    /// The robot model.
    pub robot: RobotModel,
    /// The disturbance model.
    pub disturbance: Disturbance,
}

impl Mapping {
    /// The flags of `simulate`, `optimize` and `verify` that give this robot and world.
    pub fn flags(&self) -> String {
        let mut out = format!("--dt {} --robot-radius {}", self.dt, self.robot.radius);
        let limits = [
            ("max-speed", self.robot.max_speed),
            ("max-accel", self.robot.max_accel),
            ("actuator-lag", self.robot.actuator_lag),
        ];
        for (flag, value) in limits {
            if let Some(v) = value {
                out += &format!(" --{flag} {v}");
            }
        }
        let d = &self.disturbance;
        out += &format!(
            " --noise-position {} --noise-velocity {} --delay {} --loss {}",
            d.position_noise, d.velocity_noise, d.delay, d.loss
        );
        out
    }
}

/// How a condition of the scale came out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The condition holds.
    Fits,
    /// It holds, but with little room, or the gains need tuning again.
    Caution,
    /// It does not hold: the flock cannot do what the scenario asks.
    DoesNotFit,
}

/// The conditions the scale needs (rules K1 to K6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Check {
    /// K1: two bodies apart at the lattice distance, the radius within r / 2.
    Bodies,
    /// K2: the top speed at least the target's.
    Speed,
    /// K3: the braking distance at the target's speed within the gap between bodies.
    Braking,
    /// K4: the gains' modes stable at the robot's period (else they need tuning again, not another robot).
    Period,
    /// K5: three standard deviations of position noise within r - d.
    Noise,
    /// K6: two robots' approach at the target's speed over the latency within the gap.
    Latency,
}

/// One condition: its verdict, the quantity checked and its bound (in
/// flocktune's units), and what it means for the robot.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Finding {
    /// The condition.
    pub check: Check,
    /// How it came out.
    pub verdict: Verdict,
    /// The quantity checked, where the robot has it.
    pub value: Option<f64>,
    /// Its bound.
    pub bound: f64,
    /// What it means and what to change, in words.
    pub message: String,
}

/// A robot against a scenario: the mapping and every condition.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fit {
    /// The robot in flocktune's units.
    pub mapping: Mapping,
    /// The scenario's name.
    pub scenario: String,
    /// The target's peak speed on the scenario's path, units/s.
    pub target_speed: f64,
    /// Every condition, in the order of [`Check`].
    pub findings: Vec<Finding>,
}

impl Fit {
    /// The worst verdict of all conditions.
    pub fn verdict(&self) -> Verdict {
        self.findings.iter().map(|f| f.verdict).max().unwrap_or(Verdict::Fits)
    }
}

/// A positive finite number of at most [`MAX_ROBOT_FIGURE`], or `error`.
fn positive(x: f64, error: FitError) -> Result<f64, FitError> {
    if x.is_finite() && x > 0.0 && x <= MAX_ROBOT_FIGURE {
        Ok(x)
    } else {
        Err(error)
    }
}

/// A finite number from 0 to [`MAX_ROBOT_FIGURE`], or `error`.
fn at_least_zero(x: f64, error: FitError) -> Result<f64, FitError> {
    if x.is_finite() && (0.0..=MAX_ROBOT_FIGURE).contains(&x) {
        Ok(x)
    } else {
        Err(error)
    }
}

/// The largest speed of `scenario`'s target over its steps, units/s (rule T2's velocity).
pub fn target_peak_speed(scenario: &Scenario) -> f64 {
    let dt = scenario.dt;
    let speed = |t: f64| match scenario.dimension {
        2 => target_velocity::<2>(&scenario.target, t, dt).norm(),
        _ => target_velocity::<3>(&scenario.target, t, dt).norm(),
    };
    (0..=scenario.steps).map(|k| speed(f64::from(k) * dt)).fold(0.0, f64::max)
}

/// The robot's figures mapped into `scenario`'s units (module docs), its
/// sensing latency rounded up to whole periods.
///
/// # Errors
///
/// A figure no robot has, or one outside the models' bounds once scaled.
pub fn map(figures: &RobotFigures, scenario: &Scenario) -> Result<Mapping, FitError> {
    let rate = positive(figures.rate_hz, FitError::Rate)?;
    if !dt_in_range(1.0 / rate) {
        return Err(FitError::Rate);
    }
    let spacing = positive(figures.spacing_m, FitError::Spacing)?;
    let radius = positive(figures.radius_m, FitError::Radius)?;
    let optional = |x: Option<f64>, e| x.map(|x| positive(x, e)).transpose();
    let max_speed = optional(figures.max_speed_m_s, FitError::MaxSpeed)?;
    let max_accel = optional(figures.max_accel_m_s2, FitError::MaxAccel)?;
    let lag = optional(figures.lag_s, FitError::Lag)?;
    let position_noise = at_least_zero(figures.position_noise_m, FitError::Noise)?;
    let velocity_noise = at_least_zero(figures.velocity_noise_m_s, FitError::Noise)?;
    let latency = at_least_zero(figures.latency_s, FitError::Latency)?;
    if !(0.0..=1.0).contains(&figures.loss) {
        return Err(FitError::Loss);
    }
    let unit = spacing / f64::from(scenario.params.d);
    let dt = 1.0 / rate;
    // A latency of whole periods within a part in a million is that many
    // periods, not one more.
    let periods = (latency / dt - 1e-6).ceil().max(0.0);
    let robot = RobotModel {
        radius: (radius / unit) as f32,
        max_speed: max_speed.map(|v| (v / unit) as f32),
        max_accel: max_accel.map(|a| (a / unit) as f32),
        actuator_lag: lag.map(|t| t as f32),
    };
    robot.validate().map_err(FitError::Robot)?;
    let disturbance = Disturbance {
        position_noise: (position_noise / unit) as f32,
        velocity_noise: (velocity_noise / unit) as f32,
        delay: if periods > f64::from(Disturbance::MAX_DELAY) {
            return Err(FitError::LatencyTooLong);
        } else {
            periods as u32
        },
        loss: figures.loss as f32,
    };
    disturbance.validate().map_err(FitError::Disturbance)?;
    Ok(Mapping { unit_m: unit, dt, robot, disturbance })
}

/// What the rules K1 to K6 look at, in the scenario's units.
#[derive(Clone, Copy)]
struct Scale<'a> {
    mapping: &'a Mapping,
    figures: &'a RobotFigures,
    params: flocktune_shared::FlockParams,
    d: f64,
    r: f64,
    radius: f64,
    gap: f64,
    target_speed: f64,
}

impl Scale<'_> {
    /// A length in the scenario's units, in metres.
    fn m(&self, x: f64) -> f64 {
        x * self.mapping.unit_m
    }

    /// Rule K1: two bodies fit at the lattice distance, 2 R < d and R <= r / 2.
    fn bodies(&self) -> Finding {
        let Scale { figures, d, r, radius, .. } = *self;
        let m = |x: f64| self.m(x);
        let bodies_fit = 2.0 * radius < d && radius <= r / 2.0;
        Finding {
            check: Check::Bodies,
            verdict: if bodies_fit { Verdict::Fits } else { Verdict::DoesNotFit },
            value: Some(2.0 * radius),
            bound: d,
            message: if bodies_fit {
                format!("two bodies ({:.3} m) fit in the spacing ({:.3} m)", m(2.0 * radius), m(d))
            } else {
                format!(
                    "two bodies ({:.3} m) do not fit in the spacing ({:.3} m): robots at the lattice distance touch; \
                     keep a spacing above {:.3} m",
                    m(2.0 * radius),
                    m(d),
                    2.0 * figures.radius_m
                )
            },
        }
    }

    /// Rule K2: the top speed at least the target's peak speed.
    fn speed(&self) -> Finding {
        let Scale { mapping, figures, target_speed, .. } = *self;
        let m = |x: f64| self.m(x);
        let speed = mapping.robot.max_speed.map(f64::from);
        match speed {
            None => Finding {
                check: Check::Speed,
                verdict: Verdict::Fits,
                value: None,
                bound: target_speed,
                message: format!("no top speed given; the target reaches {:.3} m/s", m(target_speed)),
            },
            Some(v) if v >= target_speed => Finding {
                check: Check::Speed,
                verdict: Verdict::Fits,
                value: Some(v),
                bound: target_speed,
                message: format!("top speed {:.3} m/s, above the target's {:.3} m/s", m(v), m(target_speed)),
            },
            Some(v) => Finding {
                check: Check::Speed,
                verdict: Verdict::DoesNotFit,
                value: Some(v),
                bound: target_speed,
                message: format!(
                    "top speed {:.3} m/s, below the target's {:.3} m/s: the flock cannot keep up; slow the target \
                     to at most {:.1} units/s, or keep a spacing of at most {:.3} m",
                    m(v),
                    m(target_speed),
                    v,
                    figures.spacing_m * v / target_speed
                ),
            },
        }
    }

    /// Rule K3: the braking distance from the target's speed within the gap between bodies.
    fn braking(&self) -> Finding {
        let Scale { mapping, gap, target_speed, .. } = *self;
        let m = |x: f64| self.m(x);
        let accel = mapping.robot.max_accel.map(f64::from);
        match accel {
            None => Finding {
                check: Check::Braking,
                verdict: Verdict::Fits,
                value: None,
                bound: gap,
                message: "no acceleration limit given: it stops at once".to_owned(),
            },
            Some(a) => {
                let distance = target_speed * target_speed / (2.0 * a);
                let fits = distance <= gap;
                Finding {
                    check: Check::Braking,
                    verdict: if fits { Verdict::Fits } else { Verdict::Caution },
                    value: Some(distance),
                    bound: gap,
                    message: if fits {
                        format!(
                            "stops from the target's speed in {:.3} m, within the {:.3} m between bodies",
                            m(distance),
                            m(gap)
                        )
                    } else {
                        format!(
                            "needs {:.3} m to stop from the target's speed, more than the {:.3} m between bodies: \
                             against a neighbour that stops dead it is safe only below {:.3} m/s",
                            m(distance),
                            m(gap),
                            m((2.0 * a * gap.max(0.0)).sqrt())
                        )
                    },
                }
            }
        }
    }

    /// Rule K4: `gains`' modes stable at the robot's period with the command held over it.
    fn period(&self, gains: &Gains, scenario_dt: f64) -> Finding {
        let Scale { mapping, params, .. } = *self;
        let worst = stability::modes(gains, &params, mapping.dt, 1, 6)
            .into_iter()
            .map(|mode| {
                let rho =
                    stability::spectral_radius(Integrator::Exact, mode.stiffness, mode.damping, mapping.dt);
                (rho, mode.name)
            })
            .fold((0.0, String::new()), |best, next| if next.0 > best.0 { next } else { best });
        let same_period = (mapping.dt - scenario_dt).abs() <= 1e-9 * scenario_dt;
        Finding {
            check: Check::Period,
            verdict: if worst.0 < 1.0 && same_period { Verdict::Fits } else { Verdict::Caution },
            value: Some(worst.0),
            bound: 1.0,
            message: if worst.0 >= 1.0 {
                format!(
                    "at {} s per period, with the command held over it, the gains' mode `{}` is unstable \
                     (spectral radius {:.3}): tune for this robot and period (optimize --dt {})",
                    mapping.dt, worst.1, worst.0, mapping.dt
                )
            } else if same_period {
                format!(
                    "the gains are stable at the scenario's period (worst spectral radius {:.3})",
                    worst.0
                )
            } else {
                format!(
                    "the gains are stable at {} s per period (worst spectral radius {:.3}), but were tuned at the \
                     scenario's {} s: tune at this period (optimize --dt {})",
                    mapping.dt, worst.0, scenario_dt, mapping.dt
                )
            },
        }
    }

    /// Rule K5: three standard deviations of position noise within r - d.
    fn noise(&self) -> Finding {
        let Scale { mapping, d, r, .. } = *self;
        let m = |x: f64| self.m(x);
        let three_sigma = 3.0 * f64::from(mapping.disturbance.position_noise);
        let hysteresis = r - d;
        Finding {
            check: Check::Noise,
            verdict: if three_sigma < hysteresis { Verdict::Fits } else { Verdict::Caution },
            value: Some(three_sigma),
            bound: hysteresis,
            message: if three_sigma < hysteresis {
                format!(
                    "three standard deviations of position noise ({:.4} m) within the range's margin beyond the \
                     spacing ({:.3} m)",
                    m(three_sigma),
                    m(hysteresis)
                )
            } else {
                format!(
                    "three standard deviations of position noise ({:.4} m) reach past the range's margin beyond \
                     the spacing ({:.3} m): neighbours at the lattice distance drop in and out of range",
                    m(three_sigma),
                    m(hysteresis)
                )
            },
        }
    }

    /// Rule K6: two robots closing at the target's speed over the latency, within the gap.
    fn latency(&self) -> Finding {
        let Scale { mapping, gap, target_speed, .. } = *self;
        let m = |x: f64| self.m(x);
        let periods = mapping.disturbance.delay;
        let approach = 2.0 * target_speed * f64::from(periods) * mapping.dt;
        let latency_fits = approach < gap;
        Finding {
            check: Check::Latency,
            verdict: if latency_fits { Verdict::Fits } else { Verdict::Caution },
            value: Some(approach),
            bound: gap,
            message: format!(
                "a latency of {periods} period(s): two robots closing at the target's speed come {:.3} m nearer \
                 before either acts, {} the {:.3} m between bodies",
                m(approach),
                if latency_fits { "within" } else { "more than" },
                m(gap)
            ),
        }
    }
}

/// The robot against `scenario` under `gains` (whose modes are checked at
/// the robot's period): rules K1 to K6 of `docs/robot-model.md`.
///
/// # Errors
///
/// As [`map`].
pub fn assess(figures: &RobotFigures, scenario: &Scenario, gains: &Gains) -> Result<Fit, FitError> {
    let mapping = map(figures, scenario)?;
    let params = scenario.params;
    let (d, r) = (f64::from(params.d), f64::from(params.r));
    let radius = f64::from(mapping.robot.radius);
    let target_speed = target_peak_speed(scenario);
    let scale =
        Scale { mapping: &mapping, figures, params, d, r, radius, gap: d - 2.0 * radius, target_speed };
    let findings = vec![
        scale.bodies(),
        scale.speed(),
        scale.braking(),
        scale.period(gains, scenario.dt),
        scale.noise(),
        scale.latency(),
    ];
    Ok(Fit { mapping, scenario: scenario.name.to_string(), target_speed, findings })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The realistic preset's robot (`docs/robot-model.md`) in SI, one unit as 10 cm.
    fn preset() -> RobotFigures {
        RobotFigures {
            rate_hz: 50.0,
            radius_m: 0.05,
            spacing_m: 0.65,
            max_speed_m_s: Some(6.0),
            max_accel_m_s2: Some(10.0),
            lag_s: Some(0.05),
            position_noise_m: 0.005,
            velocity_noise_m_s: 0.005,
            latency_s: 0.02,
            loss: 0.05,
        }
    }

    #[test]
    fn the_realistic_preset_maps_onto_its_own_models() {
        let scenario = Scenario::builtin("paper-free").unwrap();
        let m = map(&preset(), &scenario).unwrap();
        let close = |a: f32, b: f32| (a - b).abs() <= 1e-5 * b.abs();
        assert!((m.unit_m - 0.1).abs() < 1e-12 && (m.dt - 0.02).abs() < 1e-15);
        let robot = crate::sim::preset::SMALL_GROUND_ROBOT;
        assert!(close(m.robot.radius, robot.radius));
        assert!(close(m.robot.max_speed.unwrap(), robot.max_speed.unwrap()));
        assert!(close(m.robot.max_accel.unwrap(), robot.max_accel.unwrap()));
        assert_eq!(m.robot.actuator_lag, robot.actuator_lag);
        let d = crate::sim::preset::REALISTIC_SENSING;
        assert!(close(m.disturbance.position_noise, d.position_noise));
        assert_eq!((m.disturbance.delay, m.disturbance.loss), (d.delay, d.loss));
    }

    /// A change to the preset's figures.
    type Change = fn(&mut RobotFigures);

    #[test]
    fn each_condition_can_fail() {
        let scenario = Scenario::builtin("paper-free").unwrap();
        let gains = Gains::paper(45).unwrap();
        let fit = assess(&preset(), &scenario, &gains).unwrap();
        assert!((fit.target_speed - 35.0 * 2f64.sqrt()).abs() < 0.1, "{}", fit.target_speed);
        let verdict = |fit: &Fit, check| fit.findings.iter().find(|f| f.check == check).unwrap().verdict;
        assert_eq!(verdict(&fit, Check::Bodies), Verdict::Fits);
        assert_eq!(verdict(&fit, Check::Speed), Verdict::Fits);
        let cases: [(Change, Check, Verdict); 6] = [
            (|f| f.radius_m = 0.4, Check::Bodies, Verdict::DoesNotFit),
            (|f| f.max_speed_m_s = Some(1.0), Check::Speed, Verdict::DoesNotFit),
            (|f| f.max_accel_m_s2 = Some(1.0), Check::Braking, Verdict::Caution),
            (|f| f.rate_hz = 5.0, Check::Period, Verdict::Caution),
            (|f| f.position_noise_m = 0.05, Check::Noise, Verdict::Caution),
            (|f| f.latency_s = 0.2, Check::Latency, Verdict::Caution),
        ];
        for (change, check, expected) in cases {
            let mut figures = preset();
            change(&mut figures);
            let fit = assess(&figures, &scenario, &gains).unwrap();
            assert_eq!(verdict(&fit, check), expected, "{check:?}: {:?}", fit.findings);
            assert!(fit.verdict() >= expected);
        }
    }

    #[test]
    fn the_period_check_follows_the_gains_stability() {
        let scenario = Scenario::builtin("paper-free").unwrap();
        let period = |gains: &Gains, rate_hz| {
            let fit = assess(&RobotFigures { rate_hz, ..preset() }, &scenario, gains).unwrap();
            fit.findings.into_iter().find(|f| f.check == Check::Period).unwrap()
        };
        // Table I's 45-robot gains: the dense cluster's damping 7 c2a + c2t
        // is above 2 / dt with the command held (docs/results.md).
        let table = period(&Gains::paper(45).unwrap(), 50.0);
        assert!(table.value.unwrap() > 1.0 && table.verdict == Verdict::Caution, "{table:?}");
        let soft = Gains { c1a: 1.0, c2a: 1.0, c1b: 1.0, c2b: 1.0, c1t: 1.0, c2t: 1.0 };
        let at_50 = period(&soft, 50.0);
        assert!(at_50.value.unwrap() < 1.0 && at_50.verdict == Verdict::Fits, "{at_50:?}");
        // At 1 Hz the same damping, 8, is above 2 / dt.
        let at_1 = period(&soft, 1.0);
        assert!(at_1.value.unwrap() > 1.0 && at_1.verdict == Verdict::Caution, "{at_1:?}");
    }

    #[test]
    fn figures_no_robot_has_are_refused() {
        let scenario = Scenario::builtin("paper-free").unwrap();
        let cases: [(Change, FitError); 6] = [
            (|f| f.rate_hz = 1e-300, FitError::Rate),
            (|f| f.radius_m = f64::NAN, FitError::Radius),
            (|f| f.spacing_m = 1e300, FitError::Spacing),
            (|f| f.max_speed_m_s = Some(0.0), FitError::MaxSpeed),
            (|f| f.loss = 1.5, FitError::Loss),
            (|f| f.latency_s = 10.0, FitError::LatencyTooLong),
        ];
        for (change, expected) in cases {
            let mut figures = preset();
            change(&mut figures);
            assert_eq!(map(&figures, &scenario), Err(expected));
        }
    }
}
