//! Vehicle models (integrator, unicycle, quadrotor on SO(3)), input saturation and RK4.
