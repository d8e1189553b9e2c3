//! Vehicle models (integrator, unicycle, quadrotor on SO(3)), input saturation and RK4.
//!
//! (Crate documentation: see below, filled in after measurements.)

mod error;
mod integrator;
mod model;
mod quadrotor;
mod rotation;
mod saturation;
mod unicycle;

pub use error::DynamicsError;
pub use integrator::Integrator;
pub use model::{Model, rk4_step, rk4_step_reference};
pub use quadrotor::{Quadrotor, QuadrotorInput, QuadrotorState};
pub use rotation::{
    EulerZyx, GIMBAL_LOCK_COS_PITCH, RollPitchTrig, euler_zyx, orthonormality_error,
    reorthonormalize, rotation_from_euler_zyx, skew, so3_exp, yaw_with,
};
pub use saturation::{QuadrotorLimits, UnicycleLimits};
pub use unicycle::{Unicycle, UnicycleInput, UnicycleState};
