//! Paths with exact derivatives and the Lyapunov path-following laws for unicycles and quadrotors.
//!
//! (Full documentation below is completed with the laws.)

mod error;
mod path;
mod quadrotor;
mod unicycle;

pub use error::ControlError;
pub use path::{Circle, Helix, Lemniscate, Line, Path, Path2, Path3, PathSample};
pub use quadrotor::{QuadrotorController, QuadrotorGains, QuadrotorOutput, YAW_SINGULARITY};
pub use unicycle::{UnicycleController, UnicycleGains, UnicycleOutput};

/// How the virtual target `γ` moves (SCENARIOS.md `timing`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Timing {
    /// `γ` is a double integrator driven by the law's `γ̈` (MATH.md §3, §4): the
    /// target waits for a vehicle that lags behind.
    #[default]
    PathFollowing,
    /// Classic trajectory tracking: the caller keeps `γ̇ ≡ v_d` (`γ = γ₀ + v_d t`), the
    /// laws return `γ̈ = 0` and still report `z = γ̇ − v_d` as given; `k_γ` is unused.
    Tracking,
}

/// The speed assignment fed to a path-following law: the desired parameter rate
/// `v_d` and its time derivative `v̇_d` (from consensus, MATH.md §5, or a constant).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpeedAssignment {
    /// Desired `γ̇`, `v_d`.
    pub v_d: f64,
    /// Its time derivative `v̇_d` (zero for a constant assignment).
    pub v_d_dot: f64,
}

impl SpeedAssignment {
    /// A constant assignment: `v_d = speed`, `v̇_d = 0`.
    pub fn constant(speed: f64) -> Self {
        Self {
            v_d: speed,
            v_d_dot: 0.0,
        }
    }
}

fn check_positive(key: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ControlError::NotPositive { key, value })
    }
}

fn check_finite(key: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ControlError::NotFinite { key, value })
    }
}

/// `kgamma` is part of the law only in path-following timing.
fn check_kgamma(value: f64, timing: Timing) -> Result<(), ControlError> {
    match timing {
        Timing::PathFollowing => check_positive("kgamma", value),
        Timing::Tracking if value.is_finite() && value >= 0.0 => Ok(()),
        Timing::Tracking => Err(ControlError::Negative {
            key: "kgamma",
            value,
        }),
    }
}
