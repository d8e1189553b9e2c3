//! The quadrotor backstepping path-following law (MATH.md §4; thesis eqs. 4.25–4.42 as
//! corrected by MATH.md §7).

use std::f64::consts::PI;

use flock_dynamics::{QuadrotorInput, QuadrotorState};
use nalgebra::{Matrix3x4, Matrix4, Matrix4x3, Vector3, Vector4};

use crate::{ControlError, Path, SpeedAssignment, Timing};

/// Below this `|R₃₃| = |cos φ cos θ|` (body z axis within ~0.2 mrad of horizontal) the
/// yaw term is dropped (`n = 0`, so `ω₃ = ω₃⁰`): `ω₃*` divides by `cos φ` and is
/// meaningless there. The position law `B ζ = b` is unaffected.
pub const YAW_SINGULARITY: f64 = 1e-6;

/// Gains of the quadrotor law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorGains {
    /// Position-error gain `k_e` (positive, finite).
    pub ke: f64,
    /// Backstepping gain `k_Φ` (positive, finite).
    pub kphi: f64,
    /// Speed-error gain `k_γ`: positive and finite in path-following timing; in
    /// tracking timing it is unused and need only be finite and non-negative.
    pub kgamma: f64,
    /// Yaw gain `k_ψ` (positive, finite).
    pub kpsi: f64,
    /// Design vector `δ` (body frame, finite, `δ₃ ≠ 0`). Choose it mostly along `z_B`
    /// (the thesis's `(0, 0, 0.5)`): a small `δ₃` makes `B Bᵀ` ill-conditioned and the
    /// commanded rates huge, and only for `δ ∥ e3` is the yaw law exact. `|δ|` sets the
    /// size of the residual ball, `|e| = |δ| / (k_e + 1/k_Φ)` on a circle.
    pub delta: Vector3<f64>,
    /// Desired yaw `ψ_d` (rad, finite; any value, used modulo 2π).
    pub yaw: f64,
}

/// Everything one evaluation of the quadrotor law produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorOutput {
    /// The unsaturated input `ζ = (T, ω₁, ω₂, ω₃)`; the caller saturates it
    /// (`0 ≤ T ≤ T_max`, `|ω_i| ≤ ω_max,i`).
    pub input: QuadrotorInput,
    /// The virtual target's acceleration `γ̈ = v̇_d + eᵀt₁ + Φᵀc − k_γ z` (0 in tracking).
    pub gamma_ddot: f64,
    /// `V = ½|e|² + ½|Φ|² + ½z²`.
    pub lyapunov: f64,
    /// Body-frame position error `e = Rᵀ (p − p_d(γ))`.
    pub e: Vector3<f64>,
    /// Backstepping error `Φ = r₁ − δ`, `r₁ = v − t₁ v_d + k_e e`.
    pub phi: Vector3<f64>,
    /// The speed error `z = γ̇ − v_d`.
    pub z: f64,
}

/// The quadrotor path-following controller (MATH.md §4).
///
/// Construction validates the parameters and computes, once, the input matrix
/// `B = [−e3/m | sk(δ)]`, its pseudo-inverse `B⁺ = Bᵀ(BBᵀ)⁻¹` and the null-space
/// projector `I₄ − B⁺B`. `B⁺` is built in closed form: the null space of `B` is spanned
/// by `(0, δ)`, so the minimum-norm solution of `B ζ = b` is the one with `ω ⊥ δ`,
/// `T = −m (δ·b)/δ₃`, `ω = (b − (δ·b/δ₃) e3) × δ / |δ|²`. Since `n = (0, 0, 0, ω₃*)`, only
/// the last column of the projector is needed per call. For `δ = (0, 0, δ₃)` (the
/// thesis) `B⁺b = (−m b₃, b₂/δ₃, −b₁/δ₃, 0)` and the projector is `e₄e₄ᵀ`: that case is
/// applied entry-wise (about 10% faster per call).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorController {
    gains: QuadrotorGains,
    mass: f64,
    gravity: f64,
    timing: Timing,
    b: Matrix3x4<f64>,
    b_pinv: Matrix4x3<f64>,
    projector: Matrix4<f64>,
    /// `(I₄ − B⁺B) e₄`, so that `(I₄ − B⁺B) n = null_col ω₃*`.
    null_col: Vector4<f64>,
    /// `ψ_d` wrapped to (−π, π], so that `ψ − ψ_d ∈ (−2π, 2π)` needs one conditional
    /// shift to wrap.
    yaw_wrapped: f64,
    /// `δ₁ = δ₂ = 0` (the thesis's choice): `B⁺` is then sparse and applied entry-wise.
    delta_vertical: bool,
    /// `1/δ₃`.
    inv_delta3: f64,
}

/// `x` wrapped to (−π, π].
fn wrap_angle(x: f64) -> f64 {
    PI - (PI - x).rem_euclid(2.0 * PI)
}

impl QuadrotorController {
    /// Validates the gains, `mass` (positive, finite) and `gravity` (finite; NED, so
    /// positive means down) and precomputes `B`, `B⁺` and `I₄ − B⁺B`.
    pub fn new(
        gains: QuadrotorGains,
        mass: f64,
        gravity: f64,
        timing: Timing,
    ) -> Result<Self, ControlError> {
        crate::check_positive("ke", gains.ke)?;
        crate::check_positive("kphi", gains.kphi)?;
        crate::check_kgamma(gains.kgamma, timing)?;
        crate::check_positive("kpsi", gains.kpsi)?;
        crate::check_finite("delta[0]", gains.delta.x)?;
        crate::check_finite("delta[1]", gains.delta.y)?;
        crate::check_finite("delta[2]", gains.delta.z)?;
        crate::check_finite("yaw", gains.yaw)?;
        crate::check_positive("mass", mass)?;
        crate::check_finite("gravity", gravity)?;
        let delta = gains.delta;
        if delta.z == 0.0 {
            return Err(ControlError::ZeroDelta3);
        }
        let inv_norm2 = 1.0 / delta.norm_squared();
        let ratio = delta / delta.z; // δ/δ₃: (δ·b)/δ₃ = ratio·b
        if !inv_norm2.is_finite() || !ratio.iter().all(|r| r.is_finite()) {
            // δ₃ so small (subnormal) that B⁺ overflows: numerically δ₃ = 0.
            return Err(ControlError::ZeroDelta3);
        }

        #[rustfmt::skip]
        let b = Matrix3x4::new(
            0.0,         0.0,      -delta.z,  delta.y,
            0.0,         delta.z,   0.0,     -delta.x,
            -1.0 / mass, -delta.y,  delta.x,  0.0,
        );
        // Columns of B⁺ = the minimum-norm solutions of B ζ = e_j (see the type docs).
        let mut b_pinv = Matrix4x3::zeros();
        for j in 0..3 {
            let mut w = Vector3::zeros();
            w[j] = 1.0;
            let along = ratio[j]; // (δ·e_j)/δ₃
            w.z -= along;
            let omega = w.cross(&delta) * inv_norm2;
            b_pinv[(0, j)] = -mass * along;
            b_pinv[(1, j)] = omega.x;
            b_pinv[(2, j)] = omega.y;
            b_pinv[(3, j)] = omega.z;
        }
        let projector = Matrix4::identity() - b_pinv * b;
        let null_col = projector.column(3).into_owned();
        Ok(Self {
            gains,
            mass,
            gravity,
            timing,
            b,
            b_pinv,
            projector,
            null_col,
            yaw_wrapped: wrap_angle(gains.yaw),
            delta_vertical: delta.x == 0.0 && delta.y == 0.0,
            inv_delta3: 1.0 / delta.z,
        })
    }

    /// The gains this controller was built with.
    pub fn gains(&self) -> &QuadrotorGains {
        &self.gains
    }

    /// The vehicle mass `m` (kg).
    pub fn mass(&self) -> f64 {
        self.mass
    }

    /// Gravity `g` (m/s², along +z of NED).
    pub fn gravity(&self) -> f64 {
        self.gravity
    }

    /// How the virtual target moves.
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// `B = [−e3/m | sk(δ)]` (3×4), the map from `ζ = (T, ω)` to `Φ̇` (MATH.md §4).
    pub fn input_matrix(&self) -> &Matrix3x4<f64> {
        &self.b
    }

    /// `B⁺ = Bᵀ (B Bᵀ)⁻¹` (4×3).
    pub fn pseudo_inverse(&self) -> &Matrix4x3<f64> {
        &self.b_pinv
    }

    /// The null-space projector `I₄ − B⁺B` (4×4, rank 1: it projects on `(0, δ)`).
    pub fn null_projector(&self) -> &Matrix4<f64> {
        &self.projector
    }

    /// One evaluation of the law at `state`, path parameter `gamma` = γ, its rate
    /// `gamma_dot` = γ̇, and speed assignment `speed` = (v_d, v̇_d).
    ///
    /// ```text
    /// e  = Rᵀ(p − p_d),  t₁ = Rᵀp_d',  t₂ = Rᵀp_d'',  z = γ̇ − v_d
    /// r₁ = v − t₁v_d + k_e e,          Φ = r₁ − δ
    /// h₀ = g Rᵀe3 − t₂v_d² − t₁v̇_d + k_e(v − t₁v_d),   c = t₂v_d + k_e t₁
    /// b  = −h₀ − e − k_Φ Φ
    /// ζ  = B⁺b + (I₄ − B⁺B) n,   n = (0, 0, 0, ω₃*)
    /// ω₃* = (−k_ψ wrap(ψ − ψ_d) cos θ − sin φ ω₂⁰) / cos φ,   ω₂⁰ = (B⁺b)₂
    /// γ̈ = v̇_d + eᵀt₁ + Φᵀc − k_γ z        (tracking: γ̈ = 0)
    /// V  = ½|e|² + ½|Φ|² + ½z²
    /// ```
    ///
    /// Roll, pitch and yaw are ZYX Euler angles of `R`. With `sin θ = −R₃₁`,
    /// `cos θ sin φ = R₃₂`, `cos θ cos φ = R₃₃`, the yaw rate is computed without trig as
    /// `ω₃* = (−k_ψ wrap(ψ − ψ_d)(R₃₂² + R₃₃²) − R₃₂ ω₂⁰)/R₃₃`; `ψ = atan2(R₂₁, R₁₁)` is the
    /// only transcendental call besides the path's `sin_cos`. When `|R₃₃| <`
    /// [`YAW_SINGULARITY`] the yaw term is dropped (`n = 0`): the output stays finite.
    #[inline]
    pub fn control<P: Path<Point = Vector3<f64>>>(
        &self,
        state: &QuadrotorState,
        path: &P,
        gamma: f64,
        gamma_dot: f64,
        speed: SpeedAssignment,
    ) -> QuadrotorOutput {
        let r = &state.attitude;
        let v = state.velocity;
        let (v_d, v_d_dot) = (speed.v_d, speed.v_d_dot);
        let ke = self.gains.ke;
        let (yaw_a, yaw_k) = self.yaw_terms(r);
        let sample = path.sample(gamma);

        let e = r.tr_mul(&(state.position - sample.p));
        let t1 = r.tr_mul(&sample.dp);
        let t2 = r.tr_mul(&sample.ddp);
        let z = gamma_dot - v_d;

        let v_rel = v - t1 * v_d; // v − t₁ v_d
        let phi = v_rel + e * ke - self.gains.delta; // Φ = r₁ − δ
        // Rᵀ e3 is the third row of R.
        let gravity_body = Vector3::new(r[(2, 0)], r[(2, 1)], r[(2, 2)]) * self.gravity;
        // MATH.md §4/§7: h₀ from differentiating r₁ in full (gravity, v_d², v̇_d terms).
        let h0 = gravity_body - t2 * (v_d * v_d) - t1 * v_d_dot + v_rel * ke;
        let c = t2 * v_d + t1 * ke;
        let b = -h0 - e - phi * self.gains.kphi;

        // ζ = B⁺b + (I₄ − B⁺B) n, n = (0, 0, 0, ω₃*),
        // ω₃* = (−k_ψ wrap(ψ − ψ_d) cos θ − sin φ ω₂⁰)/cos φ = yaw_a − yaw_k ω₂⁰.
        let zeta = if self.delta_vertical {
            // δ = (0, 0, δ₃): B⁺b = (−m b₃, b₂/δ₃, −b₁/δ₃, 0) and I₄ − B⁺B = e₄e₄ᵀ.
            let omega2 = -b.x * self.inv_delta3;
            Vector4::new(
                -self.mass * b.z,
                b.y * self.inv_delta3,
                omega2,
                yaw_a - yaw_k * omega2,
            )
        } else {
            let zeta0 = self.b_pinv * b;
            zeta0 + self.null_col * (yaw_a - yaw_k * zeta0[2])
        };

        let gamma_ddot = match self.timing {
            // MATH.md §7 (corrected 4.42): cancels the z cross terms of V̇.
            Timing::PathFollowing => v_d_dot + e.dot(&t1) + phi.dot(&c) - self.gains.kgamma * z,
            Timing::Tracking => 0.0,
        };
        QuadrotorOutput {
            input: QuadrotorInput {
                thrust: zeta[0],
                omega: Vector3::new(zeta[1], zeta[2], zeta[3]),
            },
            gamma_ddot,
            lyapunov: 0.5 * (e.norm_squared() + phi.norm_squared() + z * z),
            e,
            phi,
            z,
        }
    }

    /// `ω₃*` of MATH.md §4 as `a − k ω₂⁰`, from the entries of `R` alone (so it does not
    /// wait for `B⁺b`): `a = −k_ψ wrap(ψ − ψ_d) cos²θ / R₃₃`, `k = R₃₂ / R₃₃`. Both are 0
    /// near the singularity `cos φ cos θ = 0` (the fallback `n = 0`).
    #[inline]
    fn yaw_terms(&self, r: &nalgebra::Matrix3<f64>) -> (f64, f64) {
        let r32 = r[(2, 1)]; // cos θ sin φ
        let r33 = r[(2, 2)]; // cos θ cos φ
        if r33.abs() < YAW_SINGULARITY {
            return (0.0, 0.0);
        }
        let inv_r33 = 1.0 / r33;
        let psi = r[(1, 0)].atan2(r[(0, 0)]);
        let mut yaw_error = psi - self.yaw_wrapped; // ∈ (−2π, 2π)
        if yaw_error > PI {
            yaw_error -= 2.0 * PI;
        } else if yaw_error <= -PI {
            yaw_error += 2.0 * PI;
        }
        let cos2_theta = r32 * r32 + r33 * r33;
        (
            -self.gains.kpsi * yaw_error * cos2_theta * inv_r33,
            r32 * inv_r33,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Path3;
    use nalgebra::{Matrix3, Matrix3x4, Rotation3};
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    fn gains(delta: Vector3<f64>, yaw: f64) -> QuadrotorGains {
        QuadrotorGains {
            ke: 5.0,
            kphi: 0.1,
            kgamma: 10.0,
            kpsi: 5.0,
            delta,
            yaw,
        }
    }

    fn delta() -> impl Strategy<Value = Vector3<f64>> {
        (-2.0..2.0f64, -2.0..2.0f64, 0.05..2.0f64, prop::bool::ANY)
            .prop_map(|(x, y, z, flip)| Vector3::new(x, y, if flip { -z } else { z }))
    }

    #[test]
    fn wrap_angle_maps_to_half_open_interval() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(0.0), 0.0);
        assert!((wrap_angle(3.0 * PI + 0.25) - (-PI + 0.25)).abs() < 1e-12);
        assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
        assert!((wrap_angle(1.0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn thesis_delta_gives_the_textbook_pseudo_inverse() {
        // δ = (0, 0, 0.5), m = 0.65: B⁺ maps b to T = −m b₃, ω = (b₂/δ₃, −b₁/δ₃, 0), and
        // the free direction is exactly ω₃.
        let ctrl = QuadrotorController::new(
            gains(Vector3::new(0.0, 0.0, 0.5), 0.0),
            0.65,
            9.81,
            Timing::PathFollowing,
        )
        .unwrap();
        #[rustfmt::skip]
        let expected = Matrix4x3::new(
            0.0, 0.0, -0.65,
            0.0, 2.0, 0.0,
            -2.0, 0.0, 0.0,
            0.0, 0.0, 0.0,
        );
        assert!((ctrl.pseudo_inverse() - expected).norm() < 1e-15);
        let mut null = Matrix4::zeros();
        null[(3, 3)] = 1.0;
        assert!((ctrl.null_projector() - null).norm() < 1e-15);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// B B⁺ = I₃, B (I₄ − B⁺B) = 0, and B⁺ is Bᵀ(BBᵀ)⁻¹ (computed here by a general
        /// inverse); the projector is symmetric, idempotent, rank one along (0, δ).
        #[test]
        fn pseudo_inverse_and_null_projector(delta in delta(), mass in 0.05..5.0f64) {
            let ctrl = QuadrotorController::new(gains(delta, 0.0), mass, 9.81, Timing::PathFollowing).unwrap();
            let b = ctrl.input_matrix();
            let sk = Matrix3::new(0.0, -delta.z, delta.y, delta.z, 0.0, -delta.x, -delta.y, delta.x, 0.0);
            let mut expected_b = Matrix3x4::zeros();
            expected_b[(2, 0)] = -1.0 / mass;
            expected_b.fixed_view_mut::<3, 3>(0, 1).copy_from(&sk);
            prop_assert!((b - expected_b).norm() == 0.0);

            let pinv = ctrl.pseudo_inverse();
            let scale = 1.0 + pinv.norm() * b.norm();
            prop_assert!((b * pinv - Matrix3::identity()).norm() <= 1e-12 * scale);
            let proj = ctrl.null_projector();
            prop_assert!((b * proj).norm() <= 1e-12 * scale);
            prop_assert!((proj * proj - proj).norm() <= 1e-12 * scale);
            prop_assert!((proj - proj.transpose()).norm() <= 1e-12 * scale);

            let general = b.transpose() * (b * b.transpose()).try_inverse().unwrap();
            prop_assert!((pinv - general).norm() <= 1e-9 * (1.0 + general.norm()));

            let q = Vector4::new(0.0, delta.x, delta.y, delta.z) / delta.norm();
            prop_assert!((proj - q * q.transpose()).norm() <= 1e-12 * scale);
        }

        /// For δ ∥ e3 the commanded rates give ψ̇ = (sin φ ω₂ + cos φ ω₃)/cos θ
        /// = −k_ψ wrap(ψ − ψ_d) exactly (checked with trig Euler angles), and B ζ = b
        /// keeps the position law whatever ω₃ is.
        #[test]
        fn yaw_rate_law_is_exact_for_delta_along_z(
            roll in -1.4..1.4f64,
            pitch in -1.4..1.4f64,
            yaw in -3.2..3.2f64,
            yaw_d in -10.0..10.0f64,
            d3 in 0.1..2.0f64,
            velocity in prop::array::uniform3(-3.0..3.0f64),
            gamma in -20.0..20.0f64,
        ) {
            let ctrl = QuadrotorController::new(gains(Vector3::new(0.0, 0.0, d3), yaw_d), 0.65, 9.81, Timing::PathFollowing).unwrap();
            let rotation = Rotation3::from_euler_angles(roll, pitch, yaw);
            let (phi, theta, psi) = rotation.euler_angles();
            let state = QuadrotorState {
                position: Vector3::new(1.0, -2.0, -3.0),
                attitude: *rotation.matrix(),
                velocity: Vector3::from(velocity),
            };
            let path = Path3::circle(Vector3::new(0.0, 0.0, -5.0), 10.0, 10.0, 0.0).unwrap();
            let out = ctrl.control(&state, &path, gamma, 0.5, SpeedAssignment::constant(1.0));
            let w = out.input.omega;
            let psi_dot = (phi.sin() * w.y + phi.cos() * w.z) / theta.cos();
            let expected = -ctrl.gains().kpsi * wrap_angle(psi - yaw_d);
            prop_assert!(
                (psi_dot - expected).abs() <= 1e-9 * (1.0 + w.norm()),
                "ψ̇ = {psi_dot}, wanted {expected}"
            );
        }
    }

    proptest! {
        /// The entry-wise path for δ = (0, 0, δ₃) agrees with the general `B⁺b +
        /// (I₄ − B⁺B) n` to rounding.
        #[test]
        fn vertical_delta_fast_path_matches_the_general_formula(
            d3 in 0.1..2.0f64,
            flip in prop::bool::ANY,
            mass in 0.1..3.0f64,
            roll in -1.4..1.4f64,
            pitch in -1.4..1.4f64,
            yaw in -3.2..3.2f64,
            velocity in prop::array::uniform3(-3.0..3.0f64),
            position in prop::array::uniform3(-10.0..10.0f64),
            gamma in -20.0..20.0f64,
        ) {
            let delta = Vector3::new(0.0, 0.0, if flip { -d3 } else { d3 });
            let fast = QuadrotorController::new(gains(delta, 0.5), mass, 9.81, Timing::PathFollowing).unwrap();
            prop_assert!(fast.delta_vertical);
            let general = QuadrotorController { delta_vertical: false, ..fast };
            let state = QuadrotorState {
                position: Vector3::from(position),
                attitude: *Rotation3::from_euler_angles(roll, pitch, yaw).matrix(),
                velocity: Vector3::from(velocity),
            };
            let path = Path3::helix(Vector3::new(0.0, 0.0, -5.0), 10.0, 10.0, 0.3, 0.0).unwrap();
            let speed = SpeedAssignment { v_d: 1.0, v_d_dot: 0.2 };
            let a = fast.control(&state, &path, gamma, 0.7, speed);
            let b = general.control(&state, &path, gamma, 0.7, speed);
            let za = Vector4::new(a.input.thrust, a.input.omega.x, a.input.omega.y, a.input.omega.z);
            let zb = Vector4::new(b.input.thrust, b.input.omega.x, b.input.omega.y, b.input.omega.z);
            prop_assert!((za - zb).norm() <= 1e-13 * (1.0 + zb.norm()), "{za:?} vs {zb:?}");
            prop_assert_eq!(a.gamma_ddot, b.gamma_ddot);
        }
    }

    #[test]
    fn singular_attitudes_give_finite_inputs() {
        let ctrl = QuadrotorController::new(
            gains(Vector3::new(0.0, 0.0, 0.5), 1.0),
            0.65,
            9.81,
            Timing::PathFollowing,
        )
        .unwrap();
        let path = Path3::circle(Vector3::new(0.0, 0.0, -5.0), 10.0, 10.0, 0.0).unwrap();
        let speed = SpeedAssignment::constant(1.0);
        let free = ctrl.control(
            &QuadrotorState {
                position: Vector3::zeros(),
                attitude: Matrix3::identity(),
                velocity: Vector3::zeros(),
            },
            &path,
            0.0,
            0.0,
            speed,
        );
        // Roll ±90°, pitch ±90° (gimbal lock), upside down on its side: cos φ cos θ = 0.
        for (roll, pitch) in [
            (FRAC_PI_2, 0.0),
            (-FRAC_PI_2, 0.3),
            (0.0, FRAC_PI_2),
            (0.4, -FRAC_PI_2),
        ] {
            let attitude = *Rotation3::from_euler_angles(roll, pitch, 0.7).matrix();
            assert!(attitude[(2, 2)].abs() < YAW_SINGULARITY);
            let state = QuadrotorState {
                position: Vector3::new(1.0, 2.0, 3.0),
                attitude,
                velocity: Vector3::new(0.5, -0.5, 1.0),
            };
            let out = ctrl.control(&state, &path, 1.0, 0.5, speed);
            assert!(out.input.thrust.is_finite());
            assert!(out.input.omega.iter().all(|w| w.is_finite()));
            assert!(out.gamma_ddot.is_finite() && out.lyapunov.is_finite());
            // The fallback n = 0: ω₃ is the minimum-norm rate (0 for δ ∥ e3).
            assert_eq!(out.input.omega.z, 0.0);
        }
        // Level, the yaw term is active: ω₃ = −k_ψ (ψ − ψ_d) = −5 (0 − 1).
        assert!(
            (free.input.omega.z - 5.0).abs() < 1e-12,
            "{:?}",
            free.input.omega
        );
    }
}
