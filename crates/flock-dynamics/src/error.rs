//! The error type of this crate.

/// What can be wrong with the parameters of a model or with input limits.
///
/// Every constructor that takes user values validates them and returns this
/// error instead of panicking; the per-step functions take no fallible input.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// The quadrotor mass `m` is zero, negative, infinite or NaN.
    #[error("mass must be positive and finite, got {0}")]
    InvalidMass(f64),
    /// The gravitational acceleration `g` is negative, infinite or NaN.
    #[error("gravity must be finite and non-negative, got {0}")]
    InvalidGravity(f64),
    /// The unicycle speed limit `v_max` is zero, negative, infinite or NaN.
    #[error("speed limit must be positive and finite, got {0}")]
    InvalidSpeedLimit(f64),
    /// The unicycle turn-rate limit `ω_max` is zero, negative, infinite or NaN.
    #[error("turn-rate limit must be positive and finite, got {0}")]
    InvalidTurnRateLimit(f64),
    /// The minimum thrust is negative, infinite or NaN.
    #[error("minimum thrust must be finite and non-negative, got {0}")]
    InvalidMinThrust(f64),
    /// The maximum thrust `T_max` is negative, infinite or NaN.
    #[error("maximum thrust must be finite and non-negative, got {0}")]
    InvalidMaxThrust(f64),
    /// The minimum thrust exceeds the maximum thrust.
    #[error("thrust range is inverted: minimum {min} exceeds maximum {max}")]
    InvertedThrustRange {
        /// The minimum thrust given (N).
        min: f64,
        /// The maximum thrust given (N).
        max: f64,
    },
    /// A body-rate limit `ω_max,i` is zero, negative, infinite or NaN.
    #[error("body-rate limit on axis {axis} must be positive and finite, got {value}")]
    InvalidRateLimit {
        /// The axis, 0 (roll rate ω₁), 1 (pitch rate ω₂) or 2 (yaw rate ω₃).
        axis: usize,
        /// The limit given (rad/s).
        value: f64,
    },
}
