//! How positions and velocities advance over one controller period
//! (`docs/equations.md`, rules U1, U2 and U4).

use super::target::WorldVector;
use serde::{Deserialize, Serialize};

pub use crate::limits::MAX_SUBSTEPS;

/// How positions and velocities advance over one controller period dt.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// The paper's update (rule U1): q(k+1) = q + dt p + dt^2/2 u,
    /// p(k+1) = (q(k+1) - q(k)) / dt, which makes p(k+1) = p + (dt/2) u.
    Paper,
    /// Rule U2: u held for the controller period dt (zero-order hold) while the
    /// physics advances in `substeps` semi-implicit Euler steps of dt /
    /// substeps: p += h u, then q += h p. Consistent with q' = p, p' = u.
    Symplectic {
        /// Physics sub-steps per controller period, 1 to [`MAX_SUBSTEPS`].
        substeps: u32,
    },
    /// Rule U4, a real robot's motion: the command held over the period
    /// (zero-order hold) and integrated exactly, through the actuators'
    /// first-order lag where the robot has one; the speed limit bounds the
    /// velocity at the period's end and the distance covered in it.
    Exact,
}

/// Which integrator, without its settings: how summaries name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorKind {
    /// [`Integrator::Paper`].
    Paper,
    /// [`Integrator::Symplectic`].
    Symplectic,
    /// [`Integrator::Exact`].
    Exact,
}

impl IntegratorKind {
    /// The name used on the command line and in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Symplectic => "symplectic",
            Self::Exact => "exact",
        }
    }
}

impl Integrator {
    /// The update rule a blob's conditions name for this integrator.
    pub const fn update_rule(self) -> flocktune_shared::conditions::UpdateRule {
        use flocktune_shared::conditions::UpdateRule;
        match self {
            Self::Paper => UpdateRule::Paper,
            Self::Symplectic { substeps } => UpdateRule::Symplectic(substeps),
            Self::Exact => UpdateRule::Exact,
        }
    }

    /// The integrator's kind.
    pub const fn kind(&self) -> IntegratorKind {
        match self {
            Self::Paper => IntegratorKind::Paper,
            Self::Symplectic { .. } => IntegratorKind::Symplectic,
            Self::Exact => IntegratorKind::Exact,
        }
    }

    /// The name used on the command line and in reports.
    pub const fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// Physics sub-steps per controller period (1 for the paper's update
    /// and the exact one).
    pub const fn substeps(&self) -> u32 {
        match self {
            Self::Paper | Self::Exact => 1,
            Self::Symplectic { substeps } => *substeps,
        }
    }

    /// The default for a robot (rule R4): the exact motion (rule U4) for a
    /// robot with a speed limit, an acceleration limit or an actuator lag,
    /// the paper's update for one without (the paper's world, whatever its
    /// radius).
    pub fn default_for(robot: &flocktune_shared::RobotModel) -> Self {
        if robot.max_speed.is_some() || robot.max_accel.is_some() || robot.actuator_lag.is_some() {
            Self::Exact
        } else {
            Self::Paper
        }
    }

    /// Advances one robot's position `q` and velocity `p` by `dt` under the
    /// applied acceleration `u`, its speed held to `max_speed` (rule R3);
    /// returns whether the speed limit bound.
    ///
    /// With a speed limit, the paper's update scales the new velocity back
    /// to the limit and moves the robot by dt times it; the symplectic one
    /// scales the velocity after each sub-step's kick. Without one, both are
    /// rules U1 and U2 exactly. The exact motion (rule U4) advances under
    /// `u` held, without lag ([`advance_exact`] integrates the lag).
    #[inline]
    pub fn advance<const D: usize>(
        &self,
        q: &mut WorldVector<D>,
        p: &mut WorldVector<D>,
        u: &WorldVector<D>,
        dt: f64,
        max_speed: Option<f64>,
    ) -> bool {
        let mut limited = false;
        match *self {
            Self::Paper => {
                let before = *q;
                *q += *p * dt + *u * (0.5 * dt * dt);
                *p = (*q - before) / dt;
                if let Some(v) = max_speed {
                    if limit_speed(p, v) {
                        *q = before + *p * dt;
                        limited = true;
                    }
                }
            }
            Self::Symplectic { substeps } => {
                let h = dt / f64::from(substeps);
                for _ in 0..substeps {
                    *p += *u * h;
                    if let Some(v) = max_speed {
                        limited |= limit_speed(p, v);
                    }
                    *q += *p * h;
                }
            }
            Self::Exact => {
                let mut a = *u;
                limited = advance_exact(q, p, &mut a, u, dt, None, max_speed);
            }
        }
        limited
    }
}

/// Rule U4: advances a robot's position `q`, velocity `p` and applied
/// acceleration `a` over `dt` with the (saturated) command `u` held,
/// exactly: without lag a = u and q += p dt + u dt^2 / 2, p += u dt; with a
/// first-order lag of time constant tau (a' = (u - a) / tau),
///
/// a(dt) = u + (a - u) e, p(dt) = p + u dt + (a - u) tau (1 - e),
/// q(dt) = q + p dt + u dt^2 / 2 + (a - u) tau^2 (x - 1 + e),
///
/// with x = dt / tau and e = exp(-x). With a speed limit v, a velocity
/// longer than v at the period's end is scaled back to it and a
/// displacement longer than v dt is too (rule R3): the robot never ends a
/// period faster than its limit, nor covers more than its limit allows in
/// one. Returns whether the limit bound.
#[inline]
pub fn advance_exact<const D: usize>(
    q: &mut WorldVector<D>,
    p: &mut WorldVector<D>,
    a: &mut WorldVector<D>,
    u: &WorldVector<D>,
    dt: f64,
    lag: Option<f64>,
    max_speed: Option<f64>,
) -> bool {
    let start = *q;
    match lag {
        None => {
            *q += *p * dt + *u * (0.5 * dt * dt);
            *p += *u * dt;
            *a = *u;
        }
        Some(tau) => {
            let (velocity, position, e) = lag_coefficients(dt, tau);
            let gap = *a - *u;
            *q += *p * dt + *u * (0.5 * dt * dt) + gap * position;
            *p += *u * dt + gap * velocity;
            *a = *u + gap * e;
        }
    }
    let Some(v) = max_speed else { return false };
    let mut limited = limit_speed(p, v);
    let mut moved = *q - start;
    if limit_speed(&mut moved, v * dt) {
        *q = start + moved;
        limited = true;
    }
    limited
}

/// The lag's terms over one period: tau (1 - e), tau^2 (x - 1 + e) and
/// e = exp(-x), x = dt / tau (a series where x is too small for the
/// difference to keep its digits).
pub fn lag_coefficients(dt: f64, tau: f64) -> (f64, f64, f64) {
    let x = dt / tau;
    let one_minus_e = -(-x).exp_m1();
    let rest = if x < 1e-3 { x * x * (0.5 - x / 6.0 + x * x / 24.0) } else { x - one_minus_e };
    (tau * one_minus_e, tau * tau * rest, 1.0 - one_minus_e)
}

/// Scales `p` back to norm `max` if it is longer (rule R3); whether it was.
#[inline]
pub fn limit_speed<const D: usize>(p: &mut WorldVector<D>, max: f64) -> bool {
    let n = p.norm();
    if n > max {
        *p *= max / n;
        true
    } else {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sampled barriers' per-period gains (`firmware::control::safety::
    /// sampled::Motion`, rules S5 and S9) are the simulator's own motion:
    /// one period from any state, applied acceleration and command moves a
    /// robot as the integrators here move it.
    #[test]
    fn the_sampled_barriers_motion_is_the_simulator_s() {
        use flocktune_firmware::control::safety::sampled::Motion;
        for integrator in [Integrator::Paper, Integrator::Symplectic { substeps: 7 }, Integrator::Exact] {
            for lag in [None, Some(0.05), Some(0.5), Some(0.001), Some(1e3)] {
                for dt in [0.02, 0.005, 0.1] {
                    let m = Motion::of(dt as f32, integrator.update_rule(), lag.map(|t: f64| t as f32));
                    let (q0, p0, a0, u) = (0.3, -2.0, 40.0, -70.0);
                    let (mut q, mut p, mut a) =
                        (WorldVector::<1>::new(q0), WorldVector::<1>::new(p0), WorldVector::<1>::new(a0));
                    let cmd = WorldVector::<1>::new(u);
                    match integrator {
                        Integrator::Exact => {
                            advance_exact(&mut q, &mut p, &mut a, &cmd, dt, lag, None);
                        }
                        _ => {
                            // Rule R2, then the update with the applied acceleration.
                            let blend = lag.map_or(1.0, |tau| -(-dt / tau).exp_m1());
                            a += (cmd - a) * blend;
                            integrator.advance(&mut q, &mut p, &a, dt, None);
                        }
                    }
                    let want_q = q0 + dt * p0 + f64::from(m.cq) * u + f64::from(m.kq) * a0;
                    let want_p = p0 + f64::from(m.cv) * u + f64::from(m.kv) * a0;
                    let scale = 1e-5 * (1.0 + q0.abs() + dt * p0.abs() + dt * dt * (u.abs() + a0.abs()));
                    assert!(
                        (q[0] - want_q).abs() <= scale,
                        "{integrator:?} {lag:?} {dt}: q {} vs {want_q}",
                        q[0]
                    );
                    let scale = 1e-5 * (1.0 + p0.abs() + dt * (u.abs() + a0.abs()));
                    assert!(
                        (p[0] - want_p).abs() <= scale,
                        "{integrator:?} {lag:?} {dt}: p {} vs {want_p}",
                        p[0]
                    );
                    let want_a = f64::from(m.keep) * a0 + f64::from(m.blend) * u;
                    assert!(
                        (a[0] - want_a).abs() <= 1e-5 * (a0.abs() + u.abs()),
                        "{integrator:?} {lag:?}: a"
                    );
                }
            }
        }
    }

    #[test]
    fn the_exact_motion_is_the_solution_of_its_equations() {
        // Without lag: the double integrator's own solution.
        let (mut q, mut p, mut a) =
            (WorldVector::<2>::new(1.0, 0.0), WorldVector::<2>::new(2.0, 1.0), WorldVector::<2>::zeros());
        let u = WorldVector::<2>::new(4.0, -2.0);
        assert!(!advance_exact(&mut q, &mut p, &mut a, &u, 0.5, None, None));
        assert_eq!((q, p, a), (WorldVector::<2>::new(2.5, 0.25), WorldVector::<2>::new(4.0, 0.0), u));
        // With lag, against a fine integration of q' = p, p' = a, a' = (u - a) / tau.
        for (tau, dt) in [(0.05, 0.02), (0.5, 0.02), (0.01, 0.1), (100.0, 0.02)] {
            let (q0, p0, a0) = (
                WorldVector::<2>::new(0.3, -1.0),
                WorldVector::<2>::new(5.0, 2.0),
                WorldVector::<2>::new(-30.0, 10.0),
            );
            let u = WorldVector::<2>::new(60.0, -80.0);
            let (mut q, mut p, mut a) = (q0, p0, a0);
            advance_exact(&mut q, &mut p, &mut a, &u, dt, Some(tau), None);
            let (mut fq, mut fp, mut fa) = (q0, p0, a0);
            let n = 200_000;
            let h = dt / f64::from(n);
            for _ in 0..n {
                // Midpoint (second order) steps.
                let am = fa + (u - fa) * (h / (2.0 * tau));
                let pm = fp + fa * (h / 2.0);
                fq += pm * h;
                fp += am * h;
                fa += (u - am) * (h / tau);
            }
            let scale = 1.0 + fq.norm() + fp.norm();
            assert!((q - fq).norm() < 1e-7 * scale, "tau {tau}: q {q} vs {fq}");
            assert!((p - fp).norm() < 1e-7 * scale, "tau {tau}: p {p} vs {fp}");
            assert!((a - fa).norm() < 1e-6 * (1.0 + fa.norm()), "tau {tau}: a {a} vs {fa}");
        }
    }

    #[test]
    fn the_exact_motion_keeps_the_speed_limit_at_each_end_and_over_each_period() {
        let (mut q, mut p, mut a) =
            (WorldVector::<2>::zeros(), WorldVector::<2>::new(59.9, 0.0), WorldVector::<2>::zeros());
        let u = WorldVector::<2>::new(100.0, 0.0);
        assert!(advance_exact(&mut q, &mut p, &mut a, &u, 0.02, Some(0.05), Some(60.0)));
        assert!((p.norm() - 60.0).abs() < 1e-9 && q.norm() <= 60.0 * 0.02 + 1e-12, "{q} {p}");
        // Braking is never limited.
        let (mut q, mut p, mut a) =
            (WorldVector::<2>::zeros(), WorldVector::<2>::new(60.0, 0.0), WorldVector::<2>::zeros());
        assert!(!advance_exact(&mut q, &mut p, &mut a, &(-u), 0.02, Some(0.05), Some(60.0)));
        assert!(p.x < 60.0);
    }

    #[test]
    fn the_paper_update_gains_half_the_velocity_change() {
        let (mut q, mut p) = (WorldVector::<2>::new(1.0, 0.0), WorldVector::<2>::new(2.0, 0.0));
        Integrator::Paper.advance(&mut q, &mut p, &WorldVector::<2>::new(4.0, 0.0), 0.5, None);
        // q = 1 + 0.5 * 2 + 0.125 * 4 = 2.5; p = (2.5 - 1) / 0.5 = 3 = 2 + (0.5 / 2) 4.
        assert_eq!((q.x, p.x), (2.5, 3.0));
        let (mut q, mut p) = (WorldVector::<2>::zeros(), WorldVector::<2>::zeros());
        Integrator::Symplectic { substeps: 2 }.advance(
            &mut q,
            &mut p,
            &WorldVector::<2>::new(4.0, 0.0),
            1.0,
            None,
        );
        // Two steps of h = 0.5: p = 2, q = 1; p = 4, q = 3.
        assert_eq!((q.x, p.x), (3.0, 4.0));
    }

    #[test]
    fn a_speed_limit_holds_the_velocity_and_the_displacement() {
        let (mut q, mut p) = (WorldVector::<2>::zeros(), WorldVector::<2>::new(3.0, 0.0));
        let u = WorldVector::<2>::new(0.0, 80.0);
        assert!(Integrator::Paper.advance(&mut q, &mut p, &u, 0.1, Some(4.0)));
        // Unlimited, p would be (3, 4): norm 5, scaled back to 4.
        assert!((p.norm() - 4.0).abs() < 1e-12 && (q - p * 0.1).norm() < 1e-12, "{q} {p}");
        let (mut q, mut p) = (WorldVector::<2>::zeros(), WorldVector::<2>::zeros());
        assert!(Integrator::Symplectic { substeps: 4 }.advance(&mut q, &mut p, &u, 1.0, Some(30.0)));
        assert_eq!((p.y, q.y), (30.0, 20.0 * 0.25 + 30.0 * 0.75));
        let (mut q, mut p) = (WorldVector::<2>::zeros(), WorldVector::<2>::zeros());
        assert!(!Integrator::Paper.advance(&mut q, &mut p, &u, 0.1, Some(4.0 + 1e-9)));
    }
}
