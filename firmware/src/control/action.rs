//! The action functions of Olfati-Saber (2006): phi_alpha between two
//! robots (B6) and phi_beta between a robot and a beta-agent (B8), with their constants computed once from the flocking
//! parameters (`docs/equations.md`).
//!
//! Each is returned in factored form, [`Factored`]: the bump factor is also
//! the adjacency element the velocity terms use (a_ij, B7; b_ik, B9), so the controller evaluates it once for both.

use crate::control::blocks::{phi, phi_offset, sigma1, sigma_norm_of_squared, sigma_parts, Bump};
use crate::control::math::Real;
use flocktune_shared::FlockParams;

/// An action function at one distance, as its two factors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Factored<R> {
    /// The bump factor rho_h(z / r_a) or rho_h(z / d_b): the adjacency
    /// element a_ij (B7) or b_ik (B9).
    pub bump: R,
    /// The other factor: phi(z - d_a) for phi_alpha, sigma_1(z - d_b) - 1 for phi_beta.
    pub action: R,
}

impl<R: Real> Factored<R> {
    /// The action's value, bump times action.
    #[inline]
    pub fn value(self) -> R {
        self.bump * self.action
    }
}

/// One neighbour's or beta-agent's weights in the sums of equation (4),
/// from its squared distance: what multiplies its relative position and
/// what multiplies its relative velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights<R> {
    /// phi(||z||_s) / sqrt(1 + eps ||z||^2): times q_j - q_i it is the
    /// gradient term phi_alpha(||q_j - q_i||_s) n_ij (B2, B6), or the
    /// repulsion phi_beta(||qhat - q_i||_s) nhat_ik (B8).
    pub gradient: R,
    /// The adjacency a_ij (B7) or b_ik (B9): times p_j - p_i it is the
    /// consensus (or damping) term.
    pub adjacency: R,
}

impl<R: Real> Weights<R> {
    /// The weights of an action `f` at a sigma-norm distance whose
    /// sigma-gradient factor is `inv_s` (B1, B2; both from
    /// [`sigma_parts`]'s one square root).
    #[inline(always)]
    fn of(f: Factored<R>, inv_s: R) -> Self {
        Self { gradient: inv_s * f.bump * f.action, adjacency: f.bump }
    }
}

/// phi_alpha with its constants r_a = ||r||_s, d_a = ||d||_s and phi's
/// a, b, c (B5, B6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlphaAction<R> {
    r_alpha: R,
    inv_r_alpha: R,
    d_alpha: R,
    a: R,
    b: R,
    c: R,
    bump: Bump<R>,
}

impl AlphaAction<f32> {
    /// `L` robots' constants side by side: lane k of each is
    /// `actions[k]`'s, put together by `join` (for
    /// [`crate::control::lanes::Lanes`], each lane its own robot's law).
    pub fn joined<S, const L: usize>(actions: [&Self; L], join: impl Fn([f32; L]) -> S) -> AlphaAction<S> {
        AlphaAction {
            r_alpha: join(actions.map(|a| a.r_alpha)),
            inv_r_alpha: join(actions.map(|a| a.inv_r_alpha)),
            d_alpha: join(actions.map(|a| a.d_alpha)),
            a: join(actions.map(|a| a.a)),
            b: join(actions.map(|a| a.b)),
            c: join(actions.map(|a| a.c)),
            bump: Bump::joined(actions.map(|a| &a.bump), &join),
        }
    }
}

impl<R: Real> AlphaAction<R> {
    /// The constants of phi_alpha for `params` (assumed valid: see
    /// [`flocktune_shared::FlockParams::validate`]).
    pub fn new(params: &FlockParams) -> Self {
        let eps = R::from_f32(params.eps);
        let (r, d) = (R::from_f32(params.r), R::from_f32(params.d));
        let (a, b) = (R::from_f32(params.a), R::from_f32(params.b));
        let r_alpha = sigma_norm_of_squared(r * r, eps);
        Self {
            r_alpha,
            inv_r_alpha: R::ONE / r_alpha,
            d_alpha: sigma_norm_of_squared(d * d, eps),
            a,
            b,
            c: phi_offset(a, b),
            bump: Bump::new(R::from_f32(params.h_alpha)),
        }
    }

    /// phi_alpha(z) = rho_h(z / r_a) phi(z - d_a) at a sigma-norm distance
    /// z = ||q_j - q_i||_s (B6); its bump factor is a_ij (B7).
    ///
    /// ```
    /// use flocktune_firmware::control::action::AlphaAction;
    /// use flocktune_shared::FlockParams;
    /// let alpha = AlphaAction::<f32>::new(&FlockParams::PAPER);
    /// // No force at the lattice distance, none beyond the range.
    /// assert_eq!(alpha.phi_alpha(alpha.d_alpha()).value(), 0.0);
    /// assert_eq!(alpha.phi_alpha(1.01 * alpha.r_alpha()).value(), 0.0);
    /// ```
    #[inline(always)]
    pub fn phi_alpha(&self, z: R) -> Factored<R> {
        Factored {
            bump: self.bump.eval(z * self.inv_r_alpha),
            action: phi(z - self.d_alpha, self.a, self.b, self.c),
        }
    }

    /// A neighbour's [`Weights`] in equation (4) at squared distance
    /// `dist2` = ||q_j - q_i||^2, with the sigma-norm's `eps` (B1, B2, B6, B7).
    #[inline(always)]
    pub fn weights(&self, dist2: R, eps: R) -> Weights<R> {
        let (z_sigma, inv_s) = sigma_parts(dist2, eps);
        Weights::of(self.phi_alpha(z_sigma), inv_s)
    }

    /// r_a = ||r||_s: the range in sigma-norm.
    pub fn r_alpha(&self) -> R {
        self.r_alpha
    }

    /// d_a = ||d||_s: the lattice distance in sigma-norm.
    pub fn d_alpha(&self) -> R {
        self.d_alpha
    }
}

/// phi_beta with its constant d_b = ||d'||_s (B8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BetaAction<R> {
    d_beta: R,
    inv_d_beta: R,
    bump: Bump<R>,
}

impl BetaAction<f32> {
    /// `L` robots' constants side by side: lane k of each is
    /// `actions[k]`'s, put together by `join` (see [`AlphaAction::joined`]).
    pub fn joined<S, const L: usize>(actions: [&Self; L], join: impl Fn([f32; L]) -> S) -> BetaAction<S> {
        BetaAction {
            d_beta: join(actions.map(|a| a.d_beta)),
            inv_d_beta: join(actions.map(|a| a.inv_d_beta)),
            bump: Bump::joined(actions.map(|a| &a.bump), &join),
        }
    }
}

impl<R: Real> BetaAction<R> {
    /// The constants of phi_beta for `params` (assumed valid).
    pub fn new(params: &FlockParams) -> Self {
        let eps = R::from_f32(params.eps);
        let d_obs = R::from_f32(params.d_obs);
        let d_beta = sigma_norm_of_squared(d_obs * d_obs, eps);
        Self { d_beta, inv_d_beta: R::ONE / d_beta, bump: Bump::new(R::from_f32(params.h_beta)) }
    }

    /// phi_beta(z) = rho_h(z / d_b) (sigma_1(z - d_b) - 1) at a sigma-norm
    /// distance z = ||qhat_ik - q_i||_s (B8), never positive; its
    /// bump factor is b_ik (B9).
    ///
    /// ```
    /// use flocktune_firmware::control::action::BetaAction;
    /// use flocktune_shared::FlockParams;
    /// let beta = BetaAction::<f64>::new(&FlockParams::PAPER);
    /// assert_eq!(beta.phi_beta(beta.d_beta()).value(), 0.0);
    /// assert!(beta.phi_beta(0.5 * beta.d_beta()).value() < 0.0);
    /// ```
    #[inline(always)]
    pub fn phi_beta(&self, z: R) -> Factored<R> {
        Factored { bump: self.bump.eval(z * self.inv_d_beta), action: sigma1(z - self.d_beta) - R::ONE }
    }

    /// A beta-agent's [`Weights`] in equation (4) at squared distance
    /// `dist2` = ||qhat_ik - q_i||^2, with the sigma-norm's `eps` (B1, B2, B8, B9).
    #[inline(always)]
    pub fn weights(&self, dist2: R, eps: R) -> Weights<R> {
        let (z_sigma, inv_s) = sigma_parts(dist2, eps);
        Weights::of(self.phi_beta(z_sigma), inv_s)
    }

    /// d_b = ||d'||_s: the obstacle distance in sigma-norm.
    pub fn d_beta(&self) -> R {
        self.d_beta
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: FlockParams = FlockParams::PAPER;

    #[test]
    fn phi_alpha_vanishes_at_lattice_distance_and_beyond_range() {
        let alpha = AlphaAction::<f32>::new(&P);
        let (d_a, r_a) = (alpha.d_alpha(), alpha.r_alpha());
        let pa = |z| alpha.phi_alpha(z).value();
        assert_eq!(pa(d_a), 0.0);
        assert_eq!(pa(r_a * 1.001), 0.0);
        assert_eq!(pa(r_a * 1.5), 0.0);
        assert!(pa(d_a * 0.5) < 0.0, "repulsive inside the lattice distance");
        assert!(pa((d_a + r_a) * 0.5) > 0.0, "attractive between d and r");
        // The bump factor is the adjacency: 1 close in, 0 from r_a on.
        assert_eq!(alpha.phi_alpha(0.1 * r_a).bump, 1.0);
        assert_eq!(alpha.phi_alpha(r_a * 1.001).bump, 0.0);
    }

    #[test]
    fn constants_in_both_precisions_agree() {
        let (a32, a64) = (AlphaAction::<f32>::new(&P), AlphaAction::<f64>::new(&P));
        // r_a for the paper: (sqrt(1 + 0.1 * 7.8^2) - 1) / 0.1 = 16.3053...
        let eps = f64::from(P.eps);
        let r_a = ((1.0 + eps * f64::from(P.r).powi(2)).sqrt() - 1.0) / eps;
        assert!((a64.r_alpha() - r_a).abs() < 1e-12);
        assert!((f64::from(a32.r_alpha()) - r_a).abs() < 1e-5);
        assert!((f64::from(a32.d_alpha()) - a64.d_alpha()).abs() < 1e-5);
        for z in [0.0, 3.0, 12.0, 14.0, 16.0] {
            let (x, y) = (a32.phi_alpha(z as f32).value(), a64.phi_alpha(z).value());
            // micromath's cosine is within 2e-3; phi is bounded by (a + b) / 2 = 5.
            assert!((f64::from(x) - y).abs() < 2e-2, "z = {z}: {x} against {y}");
        }
    }

    #[test]
    fn phi_beta_is_repulsive_inside_d_b_and_zero_beyond() {
        let beta = BetaAction::<f32>::new(&P);
        let d_b = beta.d_beta();
        assert_eq!(beta.phi_beta(d_b).value(), 0.0);
        assert_eq!(beta.phi_beta(d_b * 2.0).value(), 0.0);
        // At z = 0: sigma1(-d_b) - 1 times rho(0) = 1.
        assert_eq!(beta.phi_beta(0.0).value(), sigma1(-d_b) - 1.0);
        assert!(beta.phi_beta(0.5 * d_b).value() < 0.0);
    }
}
