//! The single integrator `ẋ = u` (the agents of the consensus examples,
//! MATH.md §1 and §6).

use crate::model::Model;

/// The scalar single integrator `ẋ = u`: state `x: f64`, input `u: f64`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Integrator;

impl Integrator {
    /// The exact step `x + dt · u`, which is also what RK4 gives for `ẋ = u`
    /// with `u` held (MATH.md §6).
    #[inline]
    #[must_use]
    pub fn advance(x: f64, u: f64, dt: f64) -> f64 {
        x + dt * u
    }
}

impl Model for Integrator {
    type State = f64;
    type Input = f64;

    #[inline]
    fn derivative(&self, _state: &f64, input: &f64) -> f64 {
        *input
    }

    #[inline]
    fn add_scaled(&self, state: &f64, h: f64, rate: &f64) -> f64 {
        state + h * rate
    }

    /// RK4 for `ẋ = u` collapses to `x + dt · u` (all four stages equal `u`).
    #[inline]
    fn step(&self, state: &f64, input: &f64, dt: f64) -> f64 {
        Self::advance(*state, *input, dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{rk4_step, rk4_step_reference};
    use proptest::prelude::*;

    #[test]
    fn step_is_x_plus_dt_u() {
        assert_eq!(rk4_step(&Integrator, &1.0, &2.0, 0.01), 1.02);
        assert_eq!(Integrator.derivative(&5.0, &-3.0), -3.0);
    }

    proptest! {
        #[test]
        fn agrees_with_textbook_rk4(x in -1e3f64..1e3, u in -1e3f64..1e3, dt in 1e-5f64..1.0) {
            let fast = rk4_step(&Integrator, &x, &u, dt);
            let reference = rk4_step_reference(&Integrator, &x, &u, dt);
            prop_assert!((fast - reference).abs() <= 1e-12 * (1.0 + x.abs() + (dt * u).abs()));
        }
    }
}
