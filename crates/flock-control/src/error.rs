//! The error type of this crate.

/// Why a path or a controller could not be built.
///
/// Every variant names the offending key (the scenario-file key where there is one,
/// e.g. `ke[1]`, `delta[2]`, `radius`) and, where it helps, the value.
/// Nothing in this crate panics on user input: invalid parameters are reported here,
/// at construction; the per-call control laws take already validated parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A parameter that must be strictly positive and finite (a gain, the mass, a
    /// radius, a parameter scale, the lemniscate's `a`) is not.
    #[error("`{key}` must be positive and finite, got {value}")]
    NotPositive {
        /// The key of the parameter.
        key: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// A parameter that must be non-negative and finite (`kgamma` in tracking timing,
    /// where it is unused and `0` stands for "not given") is not.
    #[error("`{key}` must be non-negative and finite, got {value}")]
    Negative {
        /// The key of the parameter.
        key: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// A parameter that may take any real value (an offset, a design-vector component,
    /// the yaw set-point, gravity, a centre or direction component, a phase, a climb)
    /// is NaN or infinite.
    #[error("`{key}` must be finite, got {value}")]
    NotFinite {
        /// The key of the parameter.
        key: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// The unicycle offset `epsilon[0]` (ε₁) is zero: `Δ = [[1, −ε₂], [0, ε₁]]` is then
    /// singular and the turn rate cannot be assigned (MATH.md §3).
    #[error(
        "`epsilon[0]` must be non-zero: the controlled point must lie ahead of or behind the wheel axle"
    )]
    ZeroEpsilon,
    /// The quadrotor design vector has `delta[2]` (δ₃) equal to zero: `B = [−e3/m | sk(δ)]`
    /// then loses rank (MATH.md §4).
    #[error(
        "`delta[2]` must be non-zero: the design vector needs a component along the thrust axis"
    )]
    ZeroDelta3,
    /// A line path has a zero direction vector.
    #[error("line `direction` must be non-zero")]
    ZeroDirection,
}
