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

/// What can be wrong with the opt-in physics of [`RigidQuadrotor`](crate::RigidQuadrotor):
/// drag coefficients, the inertia matrix, the inner rate loop, the thrust lag, or a
/// time step too long for them.
///
/// A separate enum from [`DynamicsError`] so that code matching the thesis models'
/// errors exhaustively is unaffected by the extensions.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RealismError {
    /// A drag coefficient is negative, infinite or NaN.
    #[error(
        "{kind} drag coefficient on body axis {axis} must be finite and non-negative, got {value}"
    )]
    InvalidDrag {
        /// `"linear"` (N·s/m) or `"quadratic"` (N·s²/m²).
        kind: &'static str,
        /// The body axis, 0 (x, forward), 1 (y, right) or 2 (z, down).
        axis: usize,
        /// The coefficient given.
        value: f64,
    },
    /// An entry of the inertia matrix is infinite or NaN.
    #[error("inertia entry ({row}, {col}) must be finite, got {value}")]
    InertiaNotFinite {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The entry given (kg·m²).
        value: f64,
    },
    /// The inertia matrix is not symmetric (to 1e-12 of its largest entry).
    #[error(
        "inertia must be symmetric: entry ({row}, {col}) is {value} but its transpose is {transposed}"
    )]
    InertiaNotSymmetric {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// `J[row][col]` (kg·m²).
        value: f64,
        /// `J[col][row]` (kg·m²).
        transposed: f64,
    },
    /// The inertia matrix is symmetric but not positive definite (its Cholesky
    /// factorisation fails).
    #[error("inertia must be positive definite")]
    InertiaNotPositiveDefinite,
    /// The inner loop's rate bandwidth `ω_bw` is zero, negative, infinite or NaN.
    #[error("rate bandwidth must be positive and finite, got {0}")]
    InvalidRateBandwidth(f64),
    /// The inner loop's integral gain `k_I` is negative, infinite or NaN.
    #[error("rate integral gain must be finite and non-negative, got {0}")]
    InvalidRateIntegral(f64),
    /// The thrust time constant `τ_T` is zero, negative, infinite or NaN.
    #[error("thrust time constant must be positive and finite, got {0}")]
    InvalidThrustLag(f64),
    /// The time step is not positive and finite.
    #[error("time step must be positive and finite, got {0}")]
    InvalidStep(f64),
    /// The time step is too long for the inner loop or the thrust lag: RK4 on
    /// their fast linear dynamics needs `dt · rate ≤ 1` (see
    /// [`RigidQuadrotor::max_step`](crate::RigidQuadrotor::max_step)).
    #[error("time step {dt} s exceeds {limit} s, the longest the inner loop and thrust lag allow")]
    StepTooLong {
        /// The step given (s).
        dt: f64,
        /// The longest step allowed (s).
        limit: f64,
    },
}
