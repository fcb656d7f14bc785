//! How positions and velocities advance over one controller period
//! (`docs/equations.md`, rules U1 and U2).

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
}

/// Which integrator, without its settings: how summaries name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorKind {
    /// [`Integrator::Paper`].
    Paper,
    /// [`Integrator::Symplectic`].
    Symplectic,
}

impl IntegratorKind {
    /// The name used on the command line and in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Symplectic => "symplectic",
        }
    }
}

impl Integrator {
    /// The integrator's kind.
    pub const fn kind(&self) -> IntegratorKind {
        match self {
            Self::Paper => IntegratorKind::Paper,
            Self::Symplectic { .. } => IntegratorKind::Symplectic,
        }
    }

    /// The name used on the command line and in reports.
    pub const fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// Physics sub-steps per controller period (1 for the paper's update).
    pub const fn substeps(&self) -> u32 {
        match self {
            Self::Paper => 1,
            Self::Symplectic { substeps } => *substeps,
        }
    }

    /// Advances one robot's position `q` and velocity `p` by `dt` under the
    /// applied acceleration `u`, its speed held to `max_speed` (rule R3);
    /// returns whether the speed limit bound.
    ///
    /// With a speed limit, the paper's update scales the new velocity back
    /// to the limit and moves the robot by dt times it; the symplectic one
    /// scales the velocity after each sub-step's kick. Without one, both are
    /// rules U1 and U2 exactly.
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
        }
        limited
    }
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
