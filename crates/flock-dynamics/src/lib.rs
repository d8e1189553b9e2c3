//! Vehicle models (integrator, unicycle, quadrotor on SO(3)), input saturation and RK4.
//!
//! (Crate documentation to be completed: see MATH.md §3, §4, §6.)

use nalgebra::{Matrix3, Vector3};

/// State of a unicycle (MATH.md §3): planar position and heading.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UnicycleState {
    /// Inertial x position (m).
    pub x: f64,
    /// Inertial y position (m).
    pub y: f64,
    /// Heading θ (rad), integrated, never wrapped.
    pub theta: f64,
}

/// Input of a unicycle: forward speed and turn rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UnicycleInput {
    /// Forward speed v (m/s).
    pub v: f64,
    /// Turn rate ω (rad/s).
    pub omega: f64,
}

/// State of a quadrotor (MATH.md §4): NED position, attitude `R` (body FRD → inertial NED)
/// and body-frame linear velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorState {
    /// Inertial NED position `p` (m).
    pub position: Vector3<f64>,
    /// Attitude `R ∈ SO(3)`, mapping body coordinates to inertial coordinates.
    pub attitude: Matrix3<f64>,
    /// Body-frame linear velocity `v` (m/s).
    pub velocity: Vector3<f64>,
}

/// Input of a quadrotor: collective thrust along −z_B and body rates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QuadrotorInput {
    /// Collective thrust `T` (N), acting along −z_B.
    pub thrust: f64,
    /// Body rates `ω` (rad/s).
    pub omega: Vector3<f64>,
}
