//! The unicycle path-following law (MATH.md §3; thesis eqs. 4.19–4.20 with the offset
//! `ε` in the error and the `v̇_d` term, MATH.md §7).

use flock_dynamics::{UnicycleInput, UnicycleState};
use nalgebra::Vector2;

use crate::{ControlError, Path, SpeedAssignment, Timing};

/// Gains of the unicycle law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnicycleGains {
    /// Diagonal `(k_e1, k_e2)` of `K_e`; both positive and finite.
    pub ke: [f64; 2],
    /// Speed-error gain `k_γ`: positive and finite in path-following timing; in
    /// tracking timing it is unused and need only be finite and non-negative (pass `0`
    /// when the scenario gives none).
    pub kgamma: f64,
    /// Offset `ε = (ε₁, ε₂)` of the controlled point in the body frame; finite, `ε₁ ≠ 0`.
    /// `ε₁ < 0` (behind the axle, the thesis's `(−0.5, 0)`) settles driving in reverse,
    /// `ε₁ > 0` forward.
    pub epsilon: [f64; 2],
}

/// Everything one evaluation of the unicycle law produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnicycleOutput {
    /// The unsaturated input `u = (v, ω) = Δ⁻¹ (Rᵀ p_d' v_d − K_e e)`; the caller
    /// saturates it with the vehicle's limits.
    pub input: UnicycleInput,
    /// The virtual target's acceleration `γ̈ = v̇_d + eᵀ Rᵀ p_d' − k_γ z` (0 in tracking).
    pub gamma_ddot: f64,
    /// `V = ½ eᵀe + ½ z²`.
    pub lyapunov: f64,
    /// The body-frame error of the offset point, `e = Rᵀ (p − p_d(γ)) + ε`.
    pub e: Vector2<f64>,
    /// The speed error `z = γ̇ − v_d`.
    pub z: f64,
}

/// The unicycle path-following controller (MATH.md §3).
///
/// Built once from validated gains; [`UnicycleController::control`] is then a pure
/// function of the current state, path parameter and speed assignment (no allocation,
/// no dynamic dispatch). `Δ⁻¹ = [[1, ε₂/ε₁], [0, 1/ε₁]]` is precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnicycleController {
    gains: UnicycleGains,
    timing: Timing,
    /// `ε₂/ε₁`, the (0, 1) entry of `Δ⁻¹`.
    dinv01: f64,
    /// `1/ε₁`, the (1, 1) entry of `Δ⁻¹`.
    dinv11: f64,
}

impl UnicycleController {
    /// Validates the gains (see [`UnicycleGains`] for the rules; errors name the key,
    /// e.g. `ke[1]`) and precomputes `Δ⁻¹`.
    pub fn new(gains: UnicycleGains, timing: Timing) -> Result<Self, ControlError> {
        crate::check_positive("ke[0]", gains.ke[0])?;
        crate::check_positive("ke[1]", gains.ke[1])?;
        crate::check_kgamma(gains.kgamma, timing)?;
        crate::check_finite("epsilon[0]", gains.epsilon[0])?;
        crate::check_finite("epsilon[1]", gains.epsilon[1])?;
        let [eps1, eps2] = gains.epsilon;
        if eps1 == 0.0 {
            return Err(ControlError::ZeroEpsilon);
        }
        let dinv11 = 1.0 / eps1;
        let dinv01 = eps2 * dinv11;
        if !dinv11.is_finite() || !dinv01.is_finite() {
            // ε₁ subnormal: Δ⁻¹ overflows, as useless as ε₁ = 0.
            return Err(ControlError::ZeroEpsilon);
        }
        Ok(Self {
            gains,
            timing,
            dinv01,
            dinv11,
        })
    }

    /// The gains this controller was built with.
    pub fn gains(&self) -> &UnicycleGains {
        &self.gains
    }

    /// How the virtual target moves.
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// One evaluation of the law at the state `state`, path parameter `gamma` = γ and
    /// its rate `gamma_dot` = γ̇, with the speed assignment `speed` = (v_d, v̇_d).
    ///
    /// ```text
    /// e  = Rᵀ (p − p_d(γ)) + ε,   t = Rᵀ p_d'(γ),   z = γ̇ − v_d
    /// u  = Δ⁻¹ (t v_d − K_e e)
    /// γ̈ = v̇_d + eᵀ t − k_γ z        (tracking: γ̈ = 0)
    /// V  = ½ eᵀe + ½ z²
    /// ```
    #[inline]
    pub fn control<P: Path<Point = Vector2<f64>>>(
        &self,
        state: &UnicycleState,
        path: &P,
        gamma: f64,
        gamma_dot: f64,
        speed: SpeedAssignment,
    ) -> UnicycleOutput {
        let (sin, cos) = state.theta.sin_cos();
        let sample = path.sample(gamma);
        let dx = state.x - sample.p.x;
        let dy = state.y - sample.p.y;
        // e = Rᵀ (p − p_d) + ε, with Rᵀ = [[cos, sin], [−sin, cos]].
        let e = Vector2::new(
            cos * dx + sin * dy + self.gains.epsilon[0],
            -sin * dx + cos * dy + self.gains.epsilon[1],
        );
        // t = Rᵀ p_d'(γ).
        let t = Vector2::new(
            cos * sample.dp.x + sin * sample.dp.y,
            -sin * sample.dp.x + cos * sample.dp.y,
        );
        // w = t v_d − K_e e, then u = Δ⁻¹ w.
        let w0 = t.x * speed.v_d - self.gains.ke[0] * e.x;
        let w1 = t.y * speed.v_d - self.gains.ke[1] * e.y;
        let input = UnicycleInput {
            v: w0 + self.dinv01 * w1,
            omega: self.dinv11 * w1,
        };
        let z = gamma_dot - speed.v_d;
        let gamma_ddot = match self.timing {
            // MATH.md §3 (thesis 4.20 + v̇_d): cancels the z cross term of eᵀė.
            Timing::PathFollowing => speed.v_d_dot + e.dot(&t) - self.gains.kgamma * z,
            Timing::Tracking => 0.0,
        };
        UnicycleOutput {
            input,
            gamma_ddot,
            lyapunov: 0.5 * (e.norm_squared() + z * z),
            e,
            z,
        }
    }
}
