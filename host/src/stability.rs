//! Linear stability of the integrators at given gains and dt.
//!
//! Each mode is a scalar second-order system x'' = -k x - c x' under the
//! controller (u = -k x - c v computed once per period dt). The update over
//! one period is linear, x(k+1) = A x(k), and the mode is stable when the
//! spectral radius of A is below 1:
//!
//! - `paper`: A = [[1 - k dt^2/2, dt - c dt^2/2], [-k dt/2, 1 - c dt/2]];
//! - `symplectic` with S sub-steps (u held over dt):
//!   A = [[1 - k dt^2 (S+1)/(2S), dt - c dt^2 (S+1)/(2S)], [-k dt, 1 - c dt]].
//!
//! The modes are the ones the gains set directly: the centre of mass
//! (equation 8: k = c1t, c = c2t, exact in free space), a pair of robots
//! at the lattice distance, a robot on an obstacle's surface, and a robot
//! whose every neighbour is at full velocity-consensus weight.

use crate::sim::Integrator;
use flocktune_firmware::control::action::AlphaAction;
use flocktune_firmware::control::blocks::{bump, sigma_norm_of_squared};
use flocktune_firmware::control::math::Real;
use flocktune_shared::{FlockParams, Gains};
use serde::Serialize;

/// Spectral radius of the one-period update of the mode x'' = -k x - c x'.
///
/// ```
/// use flocktune::{sim::Integrator, stability::spectral_radius};
/// // Pure damping c: the paper's update multiplies v by 1 - c dt / 2,
/// // which for c = 300, dt = 0.02 is -2: unstable.
/// let rho = spectral_radius(Integrator::Paper, 0.0, 300.0, 0.02);
/// assert!((rho - 2.0).abs() < 1e-12);
/// ```
pub fn spectral_radius(integrator: Integrator, k: f64, c: f64, dt: f64) -> f64 {
    let [[a, b], [cc, d]] = one_period(integrator, k, c, dt);
    let trace = a + d;
    let det = a * d - b * cc;
    let disc = trace * trace - 4.0 * det;
    if disc >= 0.0 {
        let r = disc.sqrt();
        ((trace + r) / 2.0).abs().max(((trace - r) / 2.0).abs())
    } else {
        det.abs().sqrt()
    }
}

/// The one-period update A of the mode x'' = -k x - c x' (the module's
/// matrices), row by row: (x, v)(k+1) = A (x, v)(k). A test pins it to
/// [`Integrator::advance`].
pub fn one_period(integrator: Integrator, k: f64, c: f64, dt: f64) -> [[f64; 2]; 2] {
    match integrator {
        Integrator::Paper => {
            [[1.0 - k * dt * dt / 2.0, dt - c * dt * dt / 2.0], [-k * dt / 2.0, 1.0 - c * dt / 2.0]]
        }
        Integrator::Exact => [[1.0 - k * dt * dt / 2.0, dt - c * dt * dt / 2.0], [-k * dt, 1.0 - c * dt]],
        Integrator::Symplectic { substeps } => {
            let s = f64::from(substeps.max(1));
            let w = dt * dt * (s + 1.0) / (2.0 * s);
            [[1.0 - k * w, dt - c * w], [-k * dt, 1.0 - c * dt]]
        }
    }
}

/// The length of the sigma-norm's gradient at separation `s`,
/// s / sqrt(1 + eps s^2) (the factor of `firmware::control::blocks::sigma_grad`).
fn sigma_gradient_length(s: f64, eps: f64) -> f64 {
    s * (1.0 + eps * s * s).inv_sqrt()
}

/// One linear mode of the closed loop.
#[derive(Clone, Debug, Serialize)]
pub struct Mode {
    /// What the mode is.
    pub name: String,
    /// Stiffness k.
    pub stiffness: f64,
    /// Damping c.
    pub damping: f64,
    /// Spectral radius under the paper's integrator.
    pub rho_paper: f64,
    /// Spectral radius under the symplectic integrator.
    pub rho_symplectic: f64,
}

/// The modes of [`spectral_radius`] for `gains`, `params`, `dt`, with `neighbours`
/// at full consensus weight in the dense-cluster mode.
pub fn modes(gains: &Gains, params: &FlockParams, dt: f64, substeps: u32, neighbours: usize) -> Vec<Mode> {
    let g = |x: f32| f64::from(x);
    let eps = g(params.eps);
    // phi_alpha and a_ij from the controller's own equations, evaluated in f64.
    let alpha = AlphaAction::<f64>::new(params);
    // Attraction between two robots at separation s (positive: pulls
    // together): phi_alpha(||s||_s) times the sigma-gradient's length.
    let force = |s: f64| {
        let z = sigma_norm_of_squared(s * s, eps);
        alpha.phi_alpha(z).value() * sigma_gradient_length(s, eps)
    };
    let d = g(params.d);
    let h = 1e-4 * d;
    let pair_stiffness = 2.0 * g(gains.c1a) * (force(d + h) - force(d - h)) / (2.0 * h) + g(gains.c1t);
    let a_lattice = bump(alpha.d_alpha() / alpha.r_alpha(), g(params.h_alpha));
    let specs = [
        ("centre of mass (eq. 8)".to_owned(), g(gains.c1t), g(gains.c2t)),
        (
            "pair separation at the lattice distance d".to_owned(),
            pair_stiffness,
            2.0 * g(gains.c2a) * a_lattice + g(gains.c2t),
        ),
        ("robot on an obstacle surface (b_ik = 1)".to_owned(), g(gains.c1t), g(gains.c2b) + g(gains.c2t)),
        (
            format!("robot with {neighbours} neighbours at a_ij = 1 (dense cluster)"),
            g(gains.c1t),
            g(gains.c2a) * (neighbours as f64 + 1.0) + g(gains.c2t),
        ),
    ];
    specs
        .into_iter()
        .map(|(name, k, damping)| Mode {
            name,
            stiffness: k,
            damping,
            rho_paper: spectral_radius(Integrator::Paper, k, damping, dt),
            rho_symplectic: spectral_radius(Integrator::Symplectic { substeps }, k, damping, dt),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damping_limits() {
        // With k = 0 the position is neutral (eigenvalue 1) and the velocity
        // eigenvalue is 1 - c dt / 2 (paper: |.| < 1 for c < 4 / dt) or
        // 1 - c dt (symplectic: c < 2 / dt).
        let dt = 0.02;
        let sym = Integrator::Symplectic { substeps: 10 };
        assert!((spectral_radius(Integrator::Paper, 0.0, 199.0, dt) - 1.0).abs() < 1e-12);
        assert!((spectral_radius(Integrator::Paper, 0.0, 201.0, dt) - 1.01).abs() < 1e-12);
        assert!((spectral_radius(sym, 0.0, 99.0, dt) - 1.0).abs() < 1e-12);
        assert!((spectral_radius(sym, 0.0, 101.0, dt) - 1.02).abs() < 1e-12);
        // Adding stiffness makes a well-damped mode strictly stable.
        assert!(spectral_radius(Integrator::Paper, 10.0, 50.0, dt) < 1.0);
        assert!(spectral_radius(sym, 10.0, 50.0, dt) < 1.0);
    }

    #[test]
    fn the_matrices_are_the_integrators_own_update() {
        // One period of Integrator::advance under u = -k x - c v, from each
        // unit state, gives A's columns: the analysis and the simulator
        // cannot drift apart.
        use crate::sim::target::WorldVector;
        for integrator in [
            Integrator::Paper,
            Integrator::Symplectic { substeps: 1 },
            Integrator::Symplectic { substeps: 10 },
            Integrator::Exact,
        ] {
            for (k, c, dt) in [(33.0, 24.6, 0.02), (940.0, 56.3, 0.02), (0.0, 300.0, 0.01), (5.0, 0.1, 0.05)]
            {
                let a = one_period(integrator, k, c, dt);
                for (col, (x, v)) in [(1.0, 0.0), (0.0, 1.0)].into_iter().enumerate() {
                    let (mut q, mut p) = (WorldVector::<1>::new(x), WorldVector::<1>::new(v));
                    let u = WorldVector::<1>::new(-k * x - c * v);
                    integrator.advance(&mut q, &mut p, &u, dt, None);
                    for (row, got) in [q[0], p[0]].into_iter().enumerate() {
                        let want = a[row][col];
                        assert!(
                            (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                            "{integrator:?}, k {k}, c {c}, dt {dt}: A[{row}][{col}] is {want}, advance gives {got}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_sigma_gradient_is_the_controllers() {
        use flocktune_firmware::Vector;
        for eps in [0.1f32, 0.5] {
            for s in [0.1f32, 1.0, 7.0, 9.5] {
                let theirs =
                    flocktune_firmware::control::blocks::sigma_grad(&Vector::<2>::new(s, 0.0), eps).norm();
                let ours = sigma_gradient_length(f64::from(s), f64::from(eps));
                assert!(
                    (ours - f64::from(theirs)).abs() < 1e-5 * ours,
                    "s {s}, eps {eps}: {ours} vs {theirs}"
                );
            }
        }
    }

    #[test]
    fn com_mode_is_stable_at_every_table_row() {
        for (_, gains) in flocktune_shared::TABLE_I {
            let m = &modes(&gains, &FlockParams::PAPER, 0.02, 10, 6)[0];
            assert!(m.rho_paper < 1.0 && m.rho_symplectic < 1.0, "{m:?}");
        }
    }
}
