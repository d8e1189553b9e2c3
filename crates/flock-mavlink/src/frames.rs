//! MAVLink telemetry ↔ the law's state (MATH.md §4 conventions).
//!
//! MAVLink's `LOCAL_POSITION_NED` gives the position `p` and the velocity `ṗ`
//! in the local NED frame (x north, y east, z down), and
//! `ATTITUDE_QUATERNION` gives the attitude as a quaternion `q = (w, x, y, z)`
//! that rotates body FRD coordinates into local NED ones, with the body rates
//! in FRD. That is exactly MATH.md §4's `R` (body → inertial):
//!
//! ```text
//!       ⎡1 − 2(y² + z²)   2(xy − wz)      2(xz + wy)   ⎤
//! R(q) = ⎢2(xy + wz)      1 − 2(x² + z²)   2(yz − wx)   ⎥,      v = Rᵀ ṗ   (body velocity)
//!       ⎣2(xz − wy)      2(yz + wx)      1 − 2(x² + y²)⎦
//! ```
//!
//! Zero rotation is `q = (1, 0, 0, 0)`; a yaw `ψ` alone is
//! `q = (cos ψ/2, 0, 0, sin ψ/2)`, and in general `R(q) = Rz(ψ) Ry(θ) Rx(φ)`
//! for the ZYX Euler angles of flock-dynamics (the tests check this against
//! [`flock_dynamics::rotation_from_euler_zyx`], and the pymavlink interop test
//! against an independent implementation).

use flock_dynamics::QuadrotorState;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// How far `|q|` may be from 1 before a quaternion is rejected as garbage
/// (single-precision senders are within ~1e-7; the rest is normalised away).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-2;

/// `R(q)` for `q = (w, x, y, z)` (body FRD → local NED), after normalising `q`.
///
/// `None` when a component is not finite or `| |q| − 1 | >`
/// [`QUATERNION_NORM_TOLERANCE`].
#[must_use]
pub fn rotation_from_quaternion(q: [f32; 4]) -> Option<Matrix3<f64>> {
    let [w, x, y, z] = q.map(f64::from);
    let norm = (w * w + x * x + y * y + z * z).sqrt();
    if !norm.is_finite() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return None;
    }
    let (w, x, y, z) = (w / norm, x / norm, y / norm, z / norm);
    Some(Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ))
}

/// The quaternion `(w, x, y, z)` of an attitude `R` (body FRD → local NED), with
/// `w ≥ 0`, as MAVLink sends it.
#[must_use]
pub fn quaternion_from_rotation(r: &Matrix3<f64>) -> [f32; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
    [q.w, q.i, q.j, q.k].map(|c| (sign * c) as f32)
}

/// The law's state from decoded telemetry: `p` and `ṗ` in NED, `R` body → NED;
/// the body velocity is `v = Rᵀ ṗ`.
#[must_use]
pub fn state_from_telemetry(
    position: Vector3<f64>,
    velocity_ned: Vector3<f64>,
    attitude: Matrix3<f64>,
) -> QuadrotorState {
    QuadrotorState {
        position,
        attitude,
        velocity: attitude.tr_mul(&velocity_ned),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flock_dynamics::{euler_zyx, rotation_from_euler_zyx};
    use std::f64::consts::FRAC_PI_2;

    fn q_of(r: &Matrix3<f64>) -> [f32; 4] {
        quaternion_from_rotation(r)
    }

    #[test]
    fn null_rotation_and_pure_yaw() {
        assert_eq!(
            rotation_from_quaternion([1.0, 0.0, 0.0, 0.0]),
            Some(Matrix3::identity())
        );
        // Yaw 90°: the nose (body x) points east (NED y).
        let half = (FRAC_PI_2 / 2.0) as f32;
        let r = rotation_from_quaternion([half.cos(), 0.0, 0.0, half.sin()]).unwrap();
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-7);
        // Roll 90° (right wing down): body y (right) points down (NED z).
        let r = rotation_from_quaternion([half.cos(), half.sin(), 0.0, 0.0]).unwrap();
        assert!((r * Vector3::y() - Vector3::z()).norm() < 1e-7);
        // Pitch 90° (nose up): body x points up (NED −z).
        let r = rotation_from_quaternion([half.cos(), 0.0, half.sin(), 0.0]).unwrap();
        assert!((r * Vector3::x() + Vector3::z()).norm() < 1e-7);
    }

    #[test]
    fn agrees_with_zyx_euler_angles_of_flock_dynamics() {
        for &(roll, pitch, yaw) in &[
            (0.1, -0.2, 0.3),
            (-1.2, 0.7, -2.9),
            (0.5, 1.4, 3.0),
            (2.5, -0.3, 1.0),
        ] {
            let r = rotation_from_euler_zyx(roll, pitch, yaw);
            let back = rotation_from_quaternion(q_of(&r)).unwrap();
            assert!((back - r).amax() < 1e-6, "{roll} {pitch} {yaw}");
            let e = euler_zyx(&back);
            assert!((e.roll - roll).abs() < 1e-6 && (e.pitch - pitch).abs() < 1e-6);
            assert!((e.yaw - yaw).abs() < 1e-6);
            // The sender's sign convention: w ≥ 0.
            assert!(q_of(&r)[0] >= 0.0);
        }
    }

    #[test]
    fn unnormalised_and_invalid_quaternions() {
        // Slightly off unit length is normalised.
        let r = rotation_from_quaternion([1.005, 0.0, 0.0, 0.0]).unwrap();
        assert!((r - Matrix3::identity()).amax() < 1e-12);
        assert_eq!(rotation_from_quaternion([0.0; 4]), None);
        assert_eq!(rotation_from_quaternion([2.0, 0.0, 0.0, 0.0]), None);
        assert_eq!(rotation_from_quaternion([f32::NAN, 0.0, 0.0, 1.0]), None);
        assert_eq!(
            rotation_from_quaternion([f32::INFINITY, 0.0, 0.0, 0.0]),
            None
        );
    }

    #[test]
    fn body_velocity_is_the_transposed_rotation_of_the_ned_velocity() {
        // Yawed 90° and flying east at 2 m/s: forward in the body frame.
        let r = rotation_from_euler_zyx(0.0, 0.0, FRAC_PI_2);
        let s = state_from_telemetry(Vector3::new(1.0, 2.0, -3.0), Vector3::new(0.0, 2.0, 0.0), r);
        assert!((s.velocity - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((s.inertial_velocity() - Vector3::new(0.0, 2.0, 0.0)).norm() < 1e-12);
        assert_eq!(s.position, Vector3::new(1.0, 2.0, -3.0));
    }
}
