//! The rigid body on SO(3) with torque input: inertia matrix and Euler's equations.

use nalgebra::{Matrix3, Vector3};

use crate::error::RealismError;
use crate::model::Model;
use crate::rotation::{orthonormality_error, reorthonormalize, skew};

/// A validated inertia matrix `J` (kg·m², body frame): finite, symmetric and
/// positive definite. Its inverse is computed once, from the Cholesky factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    matrix: Matrix3<f64>,
    inverse: Matrix3<f64>,
}

impl Inertia {
    /// Validates `j` and precomputes `J⁻¹`.
    ///
    /// Symmetry is checked to 1e-12 of the largest entry (so a matrix typed
    /// from rounded decimals passes) and then enforced exactly, `J ← (J + Jᵀ)/2`.
    ///
    /// # Errors
    /// [`RealismError::InertiaNotFinite`], [`RealismError::InertiaNotSymmetric`],
    /// [`RealismError::InertiaNotPositiveDefinite`].
    pub fn new(j: Matrix3<f64>) -> Result<Self, RealismError> {
        for row in 0..3 {
            for col in 0..3 {
                let value = j[(row, col)];
                if !value.is_finite() {
                    return Err(RealismError::InertiaNotFinite { row, col, value });
                }
            }
        }
        let scale = j.amax();
        for row in 0..3 {
            for col in row + 1..3 {
                let (value, transposed) = (j[(row, col)], j[(col, row)]);
                if (value - transposed).abs() > 1e-12 * scale {
                    return Err(RealismError::InertiaNotSymmetric {
                        row,
                        col,
                        value,
                        transposed,
                    });
                }
            }
        }
        let matrix = (j + j.transpose()) * 0.5;
        let inverse = matrix
            .cholesky()
            .map(|c| c.inverse())
            .ok_or(RealismError::InertiaNotPositiveDefinite)?;
        if !inverse.iter().all(|x| x.is_finite()) {
            return Err(RealismError::InertiaNotPositiveDefinite);
        }
        Ok(Self { matrix, inverse })
    }

    /// A diagonal inertia `diag(I_xx, I_yy, I_zz)` (principal axes along the body axes).
    ///
    /// # Errors
    /// As [`Inertia::new`]: every moment must be positive and finite.
    pub fn diagonal(ixx: f64, iyy: f64, izz: f64) -> Result<Self, RealismError> {
        Self::new(Matrix3::from_diagonal(&Vector3::new(ixx, iyy, izz)))
    }

    /// `J` (kg·m²).
    #[inline]
    #[must_use]
    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.matrix
    }

    /// `J⁻¹` (1/(kg·m²)).
    #[inline]
    #[must_use]
    pub fn inverse(&self) -> &Matrix3<f64> {
        &self.inverse
    }

    /// Euler's equation solved for `ω̇`: `ω̇ = J⁻¹ (τ − ω × Jω)`.
    #[inline]
    #[must_use]
    pub fn angular_acceleration(
        &self,
        omega: &Vector3<f64>,
        torque: &Vector3<f64>,
    ) -> Vector3<f64> {
        self.inverse * (torque - omega.cross(&(self.matrix * omega)))
    }

    /// The body angular momentum `Jω` (kg·m²/s); `R J ω` is its inertial image,
    /// constant in torque-free motion.
    #[inline]
    #[must_use]
    pub fn momentum(&self, omega: &Vector3<f64>) -> Vector3<f64> {
        self.matrix * omega
    }

    /// The rotational kinetic energy `½ ωᵀ J ω` (J).
    #[inline]
    #[must_use]
    pub fn kinetic_energy(&self, omega: &Vector3<f64>) -> f64 {
        0.5 * omega.dot(&(self.matrix * omega))
    }
}

/// State of a [`RigidBody`]: attitude `R` (body → inertial) and body rates `ω`.
///
/// As a derivative the fields hold `Ṙ` and `ω̇`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyState {
    /// Attitude `R ∈ SO(3)`.
    pub attitude: Matrix3<f64>,
    /// Body angular velocity `ω` (rad/s).
    pub omega: Vector3<f64>,
}

impl RigidBodyState {
    /// `‖RᵀR − I‖_F` of the attitude.
    #[inline]
    #[must_use]
    pub fn orthonormality_error(&self) -> f64 {
        orthonormality_error(&self.attitude)
    }
}

/// The free rigid body with a body torque `τ` as input (Euler's equations):
///
/// ```text
/// Ṙ = R sk(ω),   J ω̇ = −ω × Jω + τ
/// ```
///
/// With `τ = 0` the inertial angular momentum `R J ω` (so also `|Jω|`) and the
/// kinetic energy `½ ωᵀJω` are constants of the motion; RK4 keeps them to its
/// truncation error. This is the rotational core of
/// [`RigidQuadrotor`](crate::RigidQuadrotor) (same [`Inertia::angular_acceleration`]).
/// Integrated with the textbook RK4 followed by the Newton–Schulz
/// re-orthonormalisation of `R`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// The inertia `J`.
    pub inertia: Inertia,
}

impl Model for RigidBody {
    type State = RigidBodyState;
    /// The body torque `τ` (N·m).
    type Input = Vector3<f64>;

    #[inline]
    fn derivative(&self, state: &RigidBodyState, torque: &Vector3<f64>) -> RigidBodyState {
        RigidBodyState {
            attitude: state.attitude * skew(&state.omega),
            omega: self.inertia.angular_acceleration(&state.omega, torque),
        }
    }

    #[inline]
    fn add_scaled(&self, state: &RigidBodyState, h: f64, rate: &RigidBodyState) -> RigidBodyState {
        RigidBodyState {
            attitude: state.attitude + rate.attitude * h,
            omega: state.omega + rate.omega * h,
        }
    }

    #[inline]
    fn finish_step(&self, state: &mut RigidBodyState) {
        state.attitude = reorthonormalize(&state.attitude);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::rk4_step;
    use crate::rotation::rotation_from_euler_zyx;

    /// An asymmetric, non-diagonal inertia (principal moments 2, 3, 5 rotated).
    pub(crate) fn tumbling_inertia() -> Inertia {
        let q = rotation_from_euler_zyx(0.3, -0.7, 1.1);
        let j = q * Matrix3::from_diagonal(&Vector3::new(2.0e-2, 3.0e-2, 5.0e-2)) * q.transpose();
        Inertia::new(j).unwrap()
    }

    #[test]
    fn validation() {
        assert!(Inertia::diagonal(7.5e-3, 7.5e-3, 1.3e-2).is_ok());
        assert_eq!(
            Inertia::diagonal(1.0, 0.0, 1.0),
            Err(RealismError::InertiaNotPositiveDefinite)
        );
        assert_eq!(
            Inertia::diagonal(1.0, -1.0, 1.0),
            Err(RealismError::InertiaNotPositiveDefinite)
        );
        assert!(matches!(
            Inertia::diagonal(1.0, f64::NAN, 1.0),
            Err(RealismError::InertiaNotFinite { row: 1, col: 1, .. })
        ));
        let mut j = Matrix3::identity();
        j[(0, 2)] = 0.1;
        assert!(matches!(
            Inertia::new(j),
            Err(RealismError::InertiaNotSymmetric { row: 0, col: 2, .. })
        ));
        // Symmetric but indefinite (eigenvalues 3 and −1).
        let indefinite = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(
            Inertia::new(indefinite),
            Err(RealismError::InertiaNotPositiveDefinite)
        );
        let j = tumbling_inertia();
        assert!((j.matrix() * j.inverse() - Matrix3::identity()).amax() < 1e-12);
        assert_eq!(j.matrix(), &j.matrix().transpose());
        assert_eq!(
            RealismError::InertiaNotPositiveDefinite.to_string(),
            "inertia must be positive definite"
        );
    }

    #[test]
    fn euler_equation() {
        let j = tumbling_inertia();
        let w = Vector3::new(1.0, -2.0, 0.5);
        let tau = Vector3::new(0.01, 0.02, -0.03);
        let wd = j.angular_acceleration(&w, &tau);
        // J ω̇ + ω × Jω = τ.
        let residual = j.matrix() * wd + w.cross(&(j.matrix() * w)) - tau;
        assert!(residual.amax() < 1e-15, "{residual}");
        // Rotation about a principal axis needs no torque.
        let d = Inertia::diagonal(1.0, 2.0, 3.0).unwrap();
        assert_eq!(
            d.angular_acceleration(&Vector3::new(0.0, 4.0, 0.0), &Vector3::zeros()),
            Vector3::zeros()
        );
    }

    /// Torque-free motion conserves the inertial momentum R J ω, |Jω| and ½ωᵀJω
    /// to RK4 accuracy, and the drift is fourth order in dt.
    #[test]
    fn torque_free_rotation_conserves_momentum_and_energy() {
        let body = RigidBody {
            inertia: tumbling_inertia(),
        };
        let j = &body.inertia;
        // Spun mostly about an intermediate-ish direction: a tumbling motion.
        let start = RigidBodyState {
            attitude: rotation_from_euler_zyx(0.2, 0.1, -0.4),
            omega: Vector3::new(3.0, -4.0, 2.0),
        };
        let l0 = start.attitude * j.momentum(&start.omega);
        let e0 = j.kinetic_energy(&start.omega);
        let drift = |dt: f64| {
            let steps = (10.0 / dt).round() as usize;
            let (mut x, mut worst_l, mut worst_e, mut worst_n) = (start, 0.0f64, 0.0f64, 0.0f64);
            for _ in 0..steps {
                x = rk4_step(&body, &x, &Vector3::zeros(), dt);
                let l = x.attitude * j.momentum(&x.omega);
                worst_l = worst_l.max((l - l0).norm() / l0.norm());
                worst_n = worst_n.max((j.momentum(&x.omega).norm() - l0.norm()).abs() / l0.norm());
                worst_e = worst_e.max((j.kinetic_energy(&x.omega) - e0).abs() / e0);
            }
            (worst_l, worst_n, worst_e, x.orthonormality_error())
        };
        let (l_fine, n_fine, e_fine, so3) = drift(1e-3);
        assert!(so3 < 1e-14, "‖RᵀR − I‖ = {so3}");
        assert!(l_fine < 1e-11, "R J ω drifted by {l_fine}");
        assert!(n_fine < 1e-11, "|Jω| drifted by {n_fine}");
        assert!(e_fine < 1e-11, "energy drifted by {e_fine}");
        // At a coarse step the truncation error dominates rounding: halving dt
        // divides the momentum error by ~16 (fourth order) and the energy error
        // by ~32 (its h⁴ term happens to vanish here; measured 16.6 and 31.9).
        let (l_a, _, e_a, _) = drift(0.02);
        let (l_b, _, e_b, _) = drift(0.01);
        assert!(e_a > 1e-9 && l_a > 1e-9, "{e_a} {l_a}");
        assert!(
            (14.0..40.0).contains(&(e_a / e_b)),
            "energy ratio {}",
            e_a / e_b
        );
        assert!(
            (10.0..22.0).contains(&(l_a / l_b)),
            "momentum ratio {}",
            l_a / l_b
        );
    }
}
