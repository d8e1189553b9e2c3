//! The quadrotor's correction shaper: a first-order filter on the correction
//! with its derivative fed to the law.

use flock_control::VelocityCorrection;
use nalgebra::Vector3;

use crate::error::SafetyError;

/// Turns the filter's correction `Δ*` (which may jump from one step to the
/// next) into a continuous correction `Δ(t)` for
/// [`QuadrotorController::control_corrected`](flock_control::QuadrotorController::control_corrected):
///
/// ```text
/// Δ̇ = λ (Δ* − Δ)          held over the step,   Δ ← Δ + dt Δ̇
/// ```
///
/// Why: the quadrotor law follows a *jump* of its virtual velocity only at
/// the slow rate `k_Φ` (0.1 /s with the thesis gains), because the jump lands
/// in the backstepping error `Φ`. With `Δ̇` fed through `h₀` the vehicle's
/// velocity moves with `Δ` itself, `ṗ = (free velocity) + Δ` (see
/// `control_corrected`), so the correction reaches the vehicle at the rate
/// `λ` (1/s), at the cost of an acceleration `λ |Δ* − Δ|` the thrust and rate
/// limits must allow. When the conflict is over (`Δ* = 0`) the correction
/// decays as `(1 − λ dt)ᵏ` and is set to exactly zero below
/// [`CorrectionShaper::SNAP`] (1e-9 m/s), from which point the law is the
/// thesis law bit for bit: control is handed back to path following.
///
/// The unicycle needs no shaper: its law assigns the offset point's velocity
/// directly, so the filtered velocity applies at once
/// ([`UnicycleController::control_corrected`](flock_control::UnicycleController::control_corrected)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectionShaper {
    rate: f64,
}

impl CorrectionShaper {
    /// Below this `|Δ|` (m/s) a correction with nothing to track is zeroed.
    pub const SNAP: f64 = 1e-9;

    /// A shaper with rate `λ` (1/s, positive, finite).
    ///
    /// # Errors
    /// [`SafetyError::NotPositive`].
    pub fn new(rate: f64) -> Result<Self, SafetyError> {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(SafetyError::NotPositive {
                key: "rate",
                value: rate,
            });
        }
        Ok(Self { rate })
    }

    /// `λ` (1/s).
    #[inline]
    #[must_use]
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// The correction to hand the law this step: `Δ` (the shaper's state) and
    /// `Δ̇ = λ (Δ* − Δ)`.
    #[inline]
    #[must_use]
    pub fn command(&self, current: Vector3<f64>, target: Vector3<f64>) -> VelocityCorrection {
        VelocityCorrection {
            delta: current,
            delta_dot: (target - current) * self.rate,
        }
    }

    /// The state after the step, `Δ + dt Δ̇` (exact for `Δ̇` held), snapped to
    /// zero when it is tiny and there is nothing to track (`target = 0`).
    #[inline]
    #[must_use]
    pub fn advance(
        &self,
        command: &VelocityCorrection,
        target: Vector3<f64>,
        dt: f64,
    ) -> Vector3<f64> {
        let next = command.delta + command.delta_dot * dt;
        if target == Vector3::zeros() && next.norm_squared() < Self::SNAP * Self::SNAP {
            Vector3::zeros()
        } else {
            next
        }
    }

    /// Checks that `λ dt ≤ 1` (beyond it the discrete filter overshoots).
    ///
    /// # Errors
    /// [`SafetyError::NotPositive`] for a bad `dt` or `λ dt > 1`.
    pub fn check_step(&self, dt: f64) -> Result<(), SafetyError> {
        if !(dt.is_finite() && dt > 0.0 && self.rate * dt <= 1.0) {
            return Err(SafetyError::NotPositive {
                key: "1 - rate * dt",
                value: 1.0 - self.rate * dt,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracks_then_hands_back_exactly() {
        let shaper = CorrectionShaper::new(5.0).unwrap();
        assert!(CorrectionShaper::new(0.0).is_err());
        assert!(shaper.check_step(1e-3).is_ok() && shaper.check_step(0.5).is_err());
        let target = Vector3::new(1.0, -0.5, 0.0);
        let mut delta = Vector3::zeros();
        for _ in 0..1000 {
            let c = shaper.command(delta, target);
            delta = shaper.advance(&c, target, 1e-3);
        }
        // (1 − 5e-3)^1000 = e^{−5.0125}.
        let expected = target * (1.0 - (1.0f64 - 5e-3).powi(1000));
        assert!((delta - expected).norm() < 1e-12);
        let mut steps = 0;
        while delta != Vector3::zeros() {
            let c = shaper.command(delta, Vector3::zeros());
            delta = shaper.advance(&c, Vector3::zeros(), 1e-3);
            steps += 1;
            assert!(steps < 10_000);
        }
        // ln(1.1e9) / 5e-3 ≈ 4170 steps to reach 1e-9.
        assert!((4000..4300).contains(&steps), "{steps}");
        assert_eq!(
            shaper.command(delta, Vector3::zeros()),
            VelocityCorrection::ZERO
        );
    }
}
