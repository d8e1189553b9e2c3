//! The Lyapunov identities of MATH.md §3 and §4 as property tests.
//!
//! **Method.** Let `x` be the full closed-loop state: the vehicle state, `γ`, `γ̇` and
//! the exogenous `v_d` (which moves at the given `v̇_d`). The unsaturated closed loop is
//! `ẋ = f(x) = F(x, κ(x))`, with `κ` the control law (inputs and `γ̈`). `V` is a smooth
//! function of `x` alone, so along solutions `V̇ = ∇V(x)·f(x)`: the derivative of the
//! scalar function `s ↦ V(x + s f(x))` at `s = 0` (the chain rule; the flow's
//! curvature only enters at second order). We take that directional derivative with
//! a central difference, `D(h) = (V(x + h f) − V(x − h f)) / 2h = V̇ + O(h²)`, with
//! `f(x)` held (evaluated once at `x`), and one Richardson step,
//! `(4 D(h/2) − D(h)) / 3 = V̇ + O(h⁴)`, so that truncation is far below rounding
//! (~1e-16 · V / h). For the quadrotor the attitude is perturbed along
//! `Ṙ = R sk(ω)`: `R ± h R sk(ω)` leaves SO(3) only at O(h²), and `V` (a polynomial
//! in the entries of `R`) is differentiated along the tangent, as required.
//!
//! The identities are then checked against the closed forms
//! `−eᵀK_e e − k_γ z²` (unicycle) and `−k_e|e|² − k_Φ|Φ|² − k_γ z² + eᵀδ` (quadrotor),
//! to a relative tolerance of 1e-8 of the sum of the magnitudes of their terms (plus
//! one), including non-zero `v̇_d` (the worst error seen over 200 000 cases per test
//! was below 1e-9; dropping any single term of the laws fails at once); and in tracking timing (`γ̈ = 0`, `z` arbitrary) against
//! the identities with the uncancelled cross terms.

mod common;

use common::{path2_within, path3_within, scale2, scale3};
use flock_control::{
    Path, Path2, Path3, QuadrotorController, QuadrotorGains, SpeedAssignment, Timing,
    UnicycleController, UnicycleGains,
};
use flock_dynamics::{QuadrotorState, UnicycleState};
use nalgebra::{Matrix3, Rotation3, Vector3};
use proptest::prelude::*;

const H: f64 = 1e-2;
const REL_TOL: f64 = 1e-8;

/// `(4 D(h/2) − D(h)) / 3` for the central difference `D` of `v` at 0, with
/// `h = H / (1 + rate)`. Along the line `x + s f`, `V` is a polynomial of degree ≤ 4 in
/// `s` (differenced exactly by the Richardson step, whatever its coefficients) except
/// through the angles: the heading or attitude (rate `|ω|`) and the path phase (rate
/// `|γ̇|/scale`). `rate` is the largest of those, so `h · rate ≤ 1e-2` and the neglected
/// O((h·rate)⁴) terms (~1e-8/480 relative) stay below rounding.
fn directional_derivative(v: impl Fn(f64) -> f64, rate: f64) -> f64 {
    let d = |h: f64| (v(h) - v(-h)) / (2.0 * h);
    let h = H / (1.0 + rate);
    (4.0 * d(h / 2.0) - d(h)) / 3.0
}

fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

// ---------------------------------------------------------------- unicycle

fn unicycle_gains() -> impl Strategy<Value = UnicycleGains> {
    (
        0.1..10.0f64,
        0.1..10.0f64,
        0.1..20.0f64,
        0.1..1.0f64,
        prop::bool::ANY,
        -1.0..1.0f64,
    )
        .prop_map(|(k1, k2, kgamma, eps1, reverse, eps2)| UnicycleGains {
            ke: [k1, k2],
            kgamma,
            epsilon: [if reverse { -eps1 } else { eps1 }, eps2],
        })
}

/// Closed-loop state of a unicycle: vehicle, γ, γ̇, v_d.
#[derive(Debug, Clone, Copy)]
struct UniX {
    state: UnicycleState,
    gamma: f64,
    gamma_dot: f64,
    v_d: f64,
}

/// A state within a few metres of the path point `p_d(γ)`.
fn unicycle_x(path: &Path2) -> impl Strategy<Value = UniX> + use<> {
    let path = *path;
    (
        -20.0..20.0f64,
        -5.0..5.0f64,
        -5.0..5.0f64,
        -4.0..4.0f64,
        -2.0..2.0f64,
        -2.0..2.0f64,
    )
        .prop_map(move |(gamma, dx, dy, theta, gamma_dot, v_d)| {
            let p = path.sample(gamma).p;
            UniX {
                state: UnicycleState {
                    x: p.x + dx,
                    y: p.y + dy,
                    theta,
                },
                gamma,
                gamma_dot,
                v_d,
            }
        })
}

fn unicycle_vdot(
    ctrl: &UnicycleController,
    path: &Path2,
    x: UniX,
    v_d_dot: f64,
) -> (f64, flock_control::UnicycleOutput) {
    let speed = |x: &UniX| SpeedAssignment {
        v_d: x.v_d,
        v_d_dot,
    };
    let out = ctrl.control(&x.state, path, x.gamma, x.gamma_dot, speed(&x));
    let u = out.input;
    // f(x): the unicycle's kinematics, the virtual target and the exogenous v_d.
    let moved = |h: f64| UniX {
        state: UnicycleState {
            x: x.state.x + h * u.v * x.state.theta.cos(),
            y: x.state.y + h * u.v * x.state.theta.sin(),
            theta: x.state.theta + h * u.omega,
        },
        gamma: x.gamma + h * x.gamma_dot,
        gamma_dot: x.gamma_dot + h * out.gamma_ddot,
        v_d: x.v_d + h * v_d_dot,
    };
    let v_of = |h: f64| {
        let y = moved(h);
        ctrl.control(&y.state, path, y.gamma, y.gamma_dot, speed(&y))
            .lyapunov
    };
    let rate = u.omega.abs().max(x.gamma_dot.abs() / scale2(path));
    (directional_derivative(v_of, rate), out)
}

fn path_and_unicycle() -> impl Strategy<Value = (Path2, UniX)> {
    path2_within(0.5..10.0, 2.0..20.0).prop_flat_map(|path| (Just(path), unicycle_x(&path)))
}

// ---------------------------------------------------------------- quadrotor

fn quadrotor_gains() -> impl Strategy<Value = QuadrotorGains> {
    (
        (0.1..10.0f64, 0.05..5.0f64, 0.1..20.0f64, 0.1..10.0f64),
        (-1.0..1.0f64, -1.0..1.0f64, 0.2..1.0f64, prop::bool::ANY),
        (-4.0..4.0f64, prop::bool::weighted(0.25)),
    )
        .prop_map(
            |((ke, kphi, kgamma, kpsi), (d1, d2, d3, flip), (yaw, vertical))| {
                // A quarter of the cases use the thesis's shape δ = (0, 0, δ₃), for which
                // the law takes its entry-wise path.
                let (d1, d2) = if vertical { (0.0, 0.0) } else { (d1, d2) };
                QuadrotorGains {
                    ke,
                    kphi,
                    kgamma,
                    kpsi,
                    delta: Vector3::new(d1, d2, if flip { -d3 } else { d3 }),
                    yaw,
                }
            },
        )
}

#[derive(Debug, Clone, Copy)]
struct QuadX {
    state: QuadrotorState,
    gamma: f64,
    gamma_dot: f64,
    v_d: f64,
}

fn quadrotor_x(path: &Path3) -> impl Strategy<Value = QuadX> + use<> {
    let path = *path;
    (
        (-20.0..20.0f64, -2.0..2.0f64, -2.0..2.0f64),
        (-5.0..5.0f64, -5.0..5.0f64, -5.0..5.0f64),
        (-1.2..1.2f64, -1.2..1.2f64, -3.0..3.0f64),
        (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64),
    )
        .prop_map(
            move |((gamma, gamma_dot, v_d), (dx, dy, dz), (roll, pitch, yaw), (u, v, w))| {
                let p = path.sample(gamma).p;
                QuadX {
                    state: QuadrotorState {
                        position: p + Vector3::new(dx, dy, dz),
                        attitude: *Rotation3::from_euler_angles(roll, pitch, yaw).matrix(),
                        velocity: Vector3::new(u, v, w),
                    },
                    gamma,
                    gamma_dot,
                    v_d,
                }
            },
        )
}

fn quadrotor_vdot(
    ctrl: &QuadrotorController,
    path: &Path3,
    x: QuadX,
    v_d_dot: f64,
) -> (f64, flock_control::QuadrotorOutput) {
    let speed = |x: &QuadX| SpeedAssignment {
        v_d: x.v_d,
        v_d_dot,
    };
    let out = ctrl.control(&x.state, path, x.gamma, x.gamma_dot, speed(&x));
    let (thrust, omega) = (out.input.thrust, out.input.omega);
    let (m, g) = (ctrl.mass(), ctrl.gravity());
    let s = x.state;
    let r = s.attitude;
    // f(x): ṗ = R v, Ṙ = R sk(ω), v̇ = −ω×v + g Rᵀe3 − (T/m) e3, and the target, v_d.
    let p_dot = r * s.velocity;
    let r_dot = r * skew(&omega);
    let v_dot =
        -omega.cross(&s.velocity) + r.transpose() * Vector3::z() * g - Vector3::z() * (thrust / m);
    let moved = |h: f64| QuadX {
        state: QuadrotorState {
            position: s.position + p_dot * h,
            attitude: r + r_dot * h,
            velocity: s.velocity + v_dot * h,
        },
        gamma: x.gamma + h * x.gamma_dot,
        gamma_dot: x.gamma_dot + h * out.gamma_ddot,
        v_d: x.v_d + h * v_d_dot,
    };
    let v_of = |h: f64| {
        let y = moved(h);
        ctrl.control(&y.state, path, y.gamma, y.gamma_dot, speed(&y))
            .lyapunov
    };
    let rate = omega.amax().max(x.gamma_dot.abs() / scale3(path));
    (directional_derivative(v_of, rate), out)
}

fn path_and_quadrotor() -> impl Strategy<Value = (Path3, QuadX)> {
    path3_within(0.5..10.0, 2.0..20.0).prop_flat_map(|path| (Just(path), quadrotor_x(&path)))
}

fn gravity_and_mass() -> impl Strategy<Value = (f64, f64)> {
    (0.0..20.0f64, 0.2..3.0f64)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1024))]

    /// MATH.md §3: V̇ = −eᵀK_e e − k_γ z².
    #[test]
    fn unicycle_lyapunov_identity(
        (path, x) in path_and_unicycle(),
        gains in unicycle_gains(),
        v_d_dot in -1.0..1.0f64,
    ) {
        let ctrl = UnicycleController::new(gains, Timing::PathFollowing).unwrap();
        let (numeric, out) = unicycle_vdot(&ctrl, &path, x, v_d_dot);
        let (e, z) = (out.e, out.z);
        let terms = [
            -gains.ke[0] * e.x * e.x,
            -gains.ke[1] * e.y * e.y,
            -gains.kgamma * z * z,
        ];
        let exact: f64 = terms.iter().sum();
        let scale = 1.0 + terms.iter().map(|t| t.abs()).sum::<f64>();
        prop_assert!(
            (numeric - exact).abs() <= REL_TOL * scale,
            "dV/dt = {numeric}, identity {exact}, error {:e} (scale {scale})",
            numeric - exact
        );
    }

    /// Tracking timing (γ̈ = 0, any z): V̇ = −eᵀK_e e − z (eᵀRᵀp_d' + v̇_d).
    #[test]
    fn unicycle_lyapunov_identity_in_tracking(
        (path, x) in path_and_unicycle(),
        gains in unicycle_gains(),
        v_d_dot in -1.0..1.0f64,
    ) {
        let ctrl = UnicycleController::new(gains, Timing::Tracking).unwrap();
        let (numeric, out) = unicycle_vdot(&ctrl, &path, x, v_d_dot);
        prop_assert_eq!(out.gamma_ddot, 0.0);
        let (e, z) = (out.e, out.z);
        let dp = path.sample(x.gamma).dp;
        let (s, c) = x.state.theta.sin_cos();
        let t = nalgebra::Vector2::new(c * dp.x + s * dp.y, -s * dp.x + c * dp.y);
        let terms = [
            -gains.ke[0] * e.x * e.x,
            -gains.ke[1] * e.y * e.y,
            -z * e.dot(&t),
            -z * v_d_dot,
        ];
        let exact: f64 = terms.iter().sum();
        let scale = 1.0 + terms.iter().map(|t| t.abs()).sum::<f64>();
        prop_assert!((numeric - exact).abs() <= REL_TOL * scale, "{numeric} vs {exact}");
    }

    /// MATH.md §4: V̇ = −k_e|e|² − k_Φ|Φ|² − k_γ z² + eᵀδ.
    #[test]
    fn quadrotor_lyapunov_identity(
        (path, x) in path_and_quadrotor(),
        gains in quadrotor_gains(),
        (gravity, mass) in gravity_and_mass(),
        v_d_dot in -1.0..1.0f64,
    ) {
        let ctrl = QuadrotorController::new(gains, mass, gravity, Timing::PathFollowing).unwrap();
        let (numeric, out) = quadrotor_vdot(&ctrl, &path, x, v_d_dot);
        let (e, phi, z) = (out.e, out.phi, out.z);
        let terms = [
            -gains.ke * e.norm_squared(),
            -gains.kphi * phi.norm_squared(),
            -gains.kgamma * z * z,
            e.dot(&gains.delta),
        ];
        let exact: f64 = terms.iter().sum();
        let scale = 1.0 + terms.iter().map(|t| t.abs()).sum::<f64>();
        prop_assert!(
            (numeric - exact).abs() <= REL_TOL * scale,
            "dV/dt = {numeric}, identity {exact}, error {:e} (scale {scale})",
            numeric - exact
        );
    }

    /// Tracking timing (γ̈ = 0, any z):
    /// V̇ = −k_e|e|² − k_Φ|Φ|² + eᵀδ − z (eᵀt₁ + Φᵀc + v̇_d), c = t₂v_d + k_e t₁.
    #[test]
    fn quadrotor_lyapunov_identity_in_tracking(
        (path, x) in path_and_quadrotor(),
        gains in quadrotor_gains(),
        (gravity, mass) in gravity_and_mass(),
        v_d_dot in -1.0..1.0f64,
    ) {
        let ctrl = QuadrotorController::new(gains, mass, gravity, Timing::Tracking).unwrap();
        let (numeric, out) = quadrotor_vdot(&ctrl, &path, x, v_d_dot);
        prop_assert_eq!(out.gamma_ddot, 0.0);
        let (e, phi, z) = (out.e, out.phi, out.z);
        let sample = path.sample(x.gamma);
        let rt = x.state.attitude.transpose();
        let (t1, t2) = (rt * sample.dp, rt * sample.ddp);
        let c = t2 * x.v_d + t1 * gains.ke;
        let terms = [
            -gains.ke * e.norm_squared(),
            -gains.kphi * phi.norm_squared(),
            e.dot(&gains.delta),
            -z * e.dot(&t1),
            -z * phi.dot(&c),
            -z * v_d_dot,
        ];
        let exact: f64 = terms.iter().sum();
        let scale = 1.0 + terms.iter().map(|t| t.abs()).sum::<f64>();
        prop_assert!((numeric - exact).abs() <= REL_TOL * scale, "{numeric} vs {exact}");
    }
}
