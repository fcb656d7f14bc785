//! The validated control law: parameters, gains and the target term, with
//! the constants derived from them computed once.

use crate::blocks::{phi_offset, sigma_norm_of_squared, Bump};
use flocktune_shared::{FlockParams, Gains, ValidGains, ValidParams};

/// How the target (gamma-agent) term pulls a robot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TargetTerm {
    /// The paper's equation (4): -c1t (q_i - q_t) - c2t (p_i - p_t).
    /// The pull grows without bound with the distance to the target.
    #[default]
    Linear,
    /// Olfati-Saber's Algorithm 3: -c1t sigma_1(q_i - q_t) - c2t (p_i - p_t);
    /// the position pull is bounded by c1t, so it cannot overpower the
    /// obstacle repulsion far from the target.
    Bounded,
}

/// Everything the controller needs besides what the robot senses.
///
/// Built only from [`ValidParams`] and [`ValidGains`], so the controller can
/// trust it and never checks again.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlLaw {
    pub(crate) params: FlockParams,
    pub(crate) gains: Gains,
    pub(crate) target: TargetTerm,
    /// r^2, for the neighbour test ||q_j - q_i|| < r.
    pub(crate) r2: f32,
    /// r'^2, for the obstacle test ||qhat - q_i|| < r'.
    pub(crate) r_obs2: f32,
    /// r_a = ||r||_s.
    pub(crate) r_alpha: f32,
    /// d_a = ||d||_s.
    pub(crate) d_alpha: f32,
    /// d_b = ||d'||_s.
    pub(crate) d_beta: f32,
    /// c = |a - b| / sqrt(4ab) of phi.
    pub(crate) c: f32,
    /// 1 / r_a.
    pub(crate) inv_r_alpha: f32,
    /// 1 / d_b.
    pub(crate) inv_d_beta: f32,
    /// rho_h with h = h_alpha.
    pub(crate) alpha_bump: Bump,
    /// rho_h with h = h_beta.
    pub(crate) beta_bump: Bump,
}

impl ControlLaw {
    /// Combines validated parameters and gains with a target term.
    ///
    /// ```
    /// use flocktune_firmware::{ControlLaw, TargetTerm};
    /// use flocktune_shared::{FlockParams, Gains};
    /// let law = ControlLaw::new(
    ///     FlockParams::PAPER.validate().unwrap(),
    ///     Gains::paper(115).unwrap().validate().unwrap(),
    ///     TargetTerm::Linear,
    /// );
    /// assert_eq!(law.params().r, 7.8);
    /// ```
    pub fn new(params: ValidParams, gains: ValidGains, target: TargetTerm) -> Self {
        let params = *params.get();
        let eps = params.eps;
        let r_alpha = sigma_norm_of_squared(params.r * params.r, eps);
        let d_beta = sigma_norm_of_squared(params.d_obs * params.d_obs, eps);
        Self {
            params,
            gains: *gains.get(),
            target,
            r2: params.r * params.r,
            r_obs2: params.r_obs * params.r_obs,
            r_alpha,
            d_alpha: sigma_norm_of_squared(params.d * params.d, eps),
            d_beta,
            c: phi_offset(params.a, params.b),
            inv_r_alpha: 1.0 / r_alpha,
            inv_d_beta: 1.0 / d_beta,
            alpha_bump: Bump::new(params.h_alpha),
            beta_bump: Bump::new(params.h_beta),
        }
    }

    /// The flocking parameters.
    pub const fn params(&self) -> &FlockParams {
        &self.params
    }

    /// The gains.
    pub const fn gains(&self) -> &Gains {
        &self.gains
    }

    /// The target term.
    pub const fn target_term(&self) -> TargetTerm {
        self.target
    }
}
