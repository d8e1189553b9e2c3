//! The [`Model`] trait and the classic fixed-step RK4 integrator.

/// A vehicle model `ẋ = f(x, u)` integrated with classic RK4 under a
/// zero-order hold on `u` (MATH.md §6).
///
/// The derivative has the same type as the state (for the quadrotor the
/// `attitude` field of a derivative holds `Ṙ = R sk(ω)`), so RK4 stages are
/// linear combinations formed by [`Model::add_scaled`].
pub trait Model {
    /// The state `x` (also used for its time derivative `ẋ`).
    type State: Copy;
    /// The input `u`, held constant over a step.
    type Input: Copy;

    /// The time derivative `ẋ = f(x, u)`.
    fn derivative(&self, state: &Self::State, input: &Self::Input) -> Self::State;

    /// `state + h · rate`, component-wise: the linear combination RK4 builds
    /// its stages and its final update from.
    fn add_scaled(&self, state: &Self::State, h: f64, rate: &Self::State) -> Self::State;

    /// Upkeep after a full step (keeping the quadrotor attitude on SO(3));
    /// nothing by default. Never called inside RK4 stages.
    #[inline]
    fn finish_step(&self, _state: &mut Self::State) {}

    /// One classic RK4 step of length `dt` with the input held constant,
    /// followed by [`Model::finish_step`].
    ///
    /// The default is the textbook scheme, [`rk4_step_reference`]. A model
    /// may override it with an algebraically identical, cheaper evaluation
    /// (this crate's models do); it must then agree with the reference to
    /// rounding (their tests require 1e-12).
    #[inline]
    fn step(&self, state: &Self::State, input: &Self::Input, dt: f64) -> Self::State {
        rk4_step_reference(self, state, input, dt)
    }
}

/// One classic fixed-step RK4 step `x(t) → x(t + dt)` with the input held
/// constant over the step (zero-order hold, MATH.md §6), including the
/// model's SO(3) upkeep. Statically dispatched: this is the simulation hot
/// path, it allocates nothing.
#[inline]
pub fn rk4_step<M: Model + ?Sized>(
    model: &M,
    state: &M::State,
    input: &M::Input,
    dt: f64,
) -> M::State {
    model.step(state, input, dt)
}

/// The textbook RK4 step, straight from the derivative:
///
/// ```text
/// k₁ = f(x, u)             k₂ = f(x + dt/2 k₁, u)
/// k₃ = f(x + dt/2 k₂, u)   k₄ = f(x + dt k₃, u)
/// x⁺ = x + dt/6 (k₁ + 2k₂ + 2k₃ + k₄),   then finish_step(x⁺)
/// ```
///
/// This is the reference formulation (for the quadrotor: RK4 on `p`, the 9
/// entries of `R` and `v`, then re-orthonormalisation). [`rk4_step`] uses the
/// model's specialised [`Model::step`], which must agree with this.
#[inline]
pub fn rk4_step_reference<M: Model + ?Sized>(
    model: &M,
    state: &M::State,
    input: &M::Input,
    dt: f64,
) -> M::State {
    let half = 0.5 * dt;
    let k1 = model.derivative(state, input);
    let k2 = model.derivative(&model.add_scaled(state, half, &k1), input);
    let k3 = model.derivative(&model.add_scaled(state, half, &k2), input);
    let k4 = model.derivative(&model.add_scaled(state, dt, &k3), input);
    let sum = model.add_scaled(
        &model.add_scaled(&model.add_scaled(&k1, 2.0, &k2), 2.0, &k3),
        1.0,
        &k4,
    );
    let mut next = model.add_scaled(state, dt / 6.0, &sum);
    model.finish_step(&mut next);
    next
}
