//! The error type of this crate.

/// What can be wrong with the parameters of the safety layer or with the
/// data handed to it.
///
/// Constructors validate and return this instead of panicking; the per-step
/// functions take already validated parameters.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SafetyError {
    /// A parameter that must be positive and finite is not.
    #[error("`{key}` must be positive and finite, got {value}")]
    NotPositive {
        /// The parameter's name.
        key: &'static str,
        /// The value given.
        value: f64,
    },
    /// A parameter that must be finite is not.
    #[error("`{key}` must be finite, got {value}")]
    NotFinite {
        /// The parameter's name.
        key: &'static str,
        /// The value given.
        value: f64,
    },
    /// The share of each pairwise constraint an agent takes is outside (0, 1].
    #[error("`share` must be in (0, 1], got {0}")]
    ShareOutOfRange(f64),
    /// The interaction radius is below the safe distance: pairs closer than
    /// `d_safe` would go unseen.
    #[error("interaction radius {radius} m is below the safe distance {d_safe} m")]
    RadiusBelowSafeDistance {
        /// The radius given (m).
        radius: f64,
        /// The safe distance (m).
        d_safe: f64,
    },
    /// The QP iteration budget is zero.
    #[error("`max_sweeps` must be at least 1")]
    NoSweeps,
    /// More agents than the grid's 32-bit indices address.
    #[error("{0} agents exceed the grid's capacity of 2³² − 1")]
    TooManyAgents(usize),
    /// Two per-agent slices differ in length.
    #[error("`{key}` has {got} entries, expected {expected} (one per agent)")]
    LengthMismatch {
        /// Which slice.
        key: &'static str,
        /// Its length.
        got: usize,
        /// The number of agents.
        expected: usize,
    },
}
