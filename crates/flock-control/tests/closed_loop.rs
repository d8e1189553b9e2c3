//! Closed-loop runs of the thesis scenarios (MATH.md §6 conventions): flock-dynamics
//! RK4 with `dt = 1e-3`, the controller sampled once per step and its inputs held, the
//! virtual target integrated exactly (`γ ← γ + dt γ̇ + ½dt²γ̈`, `γ̇ ← γ̇ + dt γ̈`).

#![allow(clippy::unwrap_used)]

use flock_control::{
    Path, Path2, Path3, QuadrotorController, QuadrotorGains, SpeedAssignment, Timing,
    UnicycleController, UnicycleGains,
};
use flock_dynamics::{
    Quadrotor, QuadrotorLimits, QuadrotorState, Unicycle, UnicycleLimits, UnicycleState, euler_zyx,
    rk4_step,
};
use nalgebra::{Vector2, Vector3};

const DT: f64 = 1e-3;

/// What a run ends with, plus a few properties checked along the way.
#[derive(Debug)]
struct Final {
    pos_err: f64,
    e_norm: f64,
    gamma: f64,
    gamma_dot: f64,
    /// The (saturated) forward speed / thrust applied over the last step.
    v: f64,
    yaw: f64,
    /// Largest increase of V between consecutive steps.
    max_v_increase: f64,
    /// Largest `‖RᵀR − I‖` seen (quadrotor).
    max_orthonormality_error: f64,
    /// Largest `|p − p_d(γ₀ + v_d t)|` over the last 10 s (tracking checks).
    late_max_pos_err: f64,
    late_min_pos_err: f64,
}

/// Advances the virtual target exactly (MATH.md §6).
fn advance_gamma(gamma: &mut f64, gamma_dot: &mut f64, gamma_ddot: f64) {
    *gamma += DT * *gamma_dot + 0.5 * DT * DT * gamma_ddot;
    *gamma_dot += DT * gamma_ddot;
}

/// How the virtual target is run: timing, `γ(0)`, constant `v_d`, and for how long.
#[derive(Debug, Clone, Copy)]
struct Run {
    timing: Timing,
    gamma0: f64,
    v_d: f64,
    duration: f64,
}

impl Run {
    fn path_following(duration: f64) -> Self {
        Self {
            timing: Timing::PathFollowing,
            gamma0: 0.0,
            v_d: 1.0,
            duration,
        }
    }

    fn tracking(gamma0: f64, duration: f64) -> Self {
        Self {
            timing: Timing::Tracking,
            gamma0,
            v_d: 1.0,
            duration,
        }
    }
}

fn steps(duration: f64) -> usize {
    (duration / DT).round() as usize
}

fn run_unicycle(
    gains: UnicycleGains,
    limits: UnicycleLimits,
    path: &Path2,
    start: UnicycleState,
    run: Run,
) -> Final {
    let Run {
        timing,
        gamma0,
        v_d,
        duration,
    } = run;
    let ctrl = UnicycleController::new(gains, timing).unwrap();
    let speed = SpeedAssignment::constant(v_d);
    let (mut state, mut gamma, mut gamma_dot) = (start, gamma0, 0.0);
    if timing == Timing::Tracking {
        gamma_dot = v_d;
    }
    let n = steps(duration);
    let late = n - steps(10.0);
    let mut last_v = f64::INFINITY;
    let mut fin = Final {
        pos_err: 0.0,
        e_norm: 0.0,
        gamma: 0.0,
        gamma_dot: 0.0,
        v: 0.0,
        yaw: 0.0,
        max_v_increase: f64::NEG_INFINITY,
        max_orthonormality_error: 0.0,
        late_max_pos_err: 0.0,
        late_min_pos_err: f64::INFINITY,
    };
    for k in 0..=n {
        let out = ctrl.control(&state, path, gamma, gamma_dot, speed);
        fin.max_v_increase = fin.max_v_increase.max(out.lyapunov - last_v);
        last_v = out.lyapunov;
        let pos_err = (Vector2::new(state.x, state.y) - path.sample(gamma).p).norm();
        if k >= late {
            fin.late_max_pos_err = fin.late_max_pos_err.max(pos_err);
            fin.late_min_pos_err = fin.late_min_pos_err.min(pos_err);
        }
        let input = limits.saturate(out.input);
        if k == n {
            fin.pos_err = pos_err;
            fin.e_norm = out.e.norm();
            fin.gamma = gamma;
            fin.gamma_dot = gamma_dot;
            fin.v = input.v;
            break;
        }
        state = rk4_step(&Unicycle, &state, &input, DT);
        match timing {
            Timing::PathFollowing => advance_gamma(&mut gamma, &mut gamma_dot, out.gamma_ddot),
            // SCENARIOS.md: γ(t) = γ₀ + v_d t exactly, from the step counter.
            Timing::Tracking => gamma = gamma0 + v_d * ((k + 1) as f64 * DT),
        }
    }
    fin
}

fn run_quadrotor(
    gains: QuadrotorGains,
    limits: QuadrotorLimits,
    path: &Path3,
    start: QuadrotorState,
    run: Run,
) -> Final {
    let Run {
        timing,
        gamma0,
        v_d,
        duration,
    } = run;
    let (mass, gravity) = (0.65, 9.81);
    let ctrl = QuadrotorController::new(gains, mass, gravity, timing).unwrap();
    let model = Quadrotor::new(mass, gravity).unwrap();
    let speed = SpeedAssignment::constant(v_d);
    let (mut state, mut gamma, mut gamma_dot) = (start, gamma0, 0.0);
    if timing == Timing::Tracking {
        gamma_dot = v_d;
    }
    let n = steps(duration);
    let late = n - steps(10.0);
    let mut last_v = f64::INFINITY;
    let mut fin = Final {
        pos_err: 0.0,
        e_norm: 0.0,
        gamma: 0.0,
        gamma_dot: 0.0,
        v: 0.0,
        yaw: 0.0,
        max_v_increase: f64::NEG_INFINITY,
        max_orthonormality_error: 0.0,
        late_max_pos_err: 0.0,
        late_min_pos_err: f64::INFINITY,
    };
    for k in 0..=n {
        let out = ctrl.control(&state, path, gamma, gamma_dot, speed);
        assert!(out.input.thrust.is_finite() && out.input.omega.iter().all(|w| w.is_finite()));
        fin.max_v_increase = fin.max_v_increase.max(out.lyapunov - last_v);
        last_v = out.lyapunov;
        let r = state.attitude;
        fin.max_orthonormality_error = fin
            .max_orthonormality_error
            .max((r.transpose() * r - nalgebra::Matrix3::identity()).norm());
        let pos_err = (state.position - path.sample(gamma).p).norm();
        if k >= late {
            fin.late_max_pos_err = fin.late_max_pos_err.max(pos_err);
            fin.late_min_pos_err = fin.late_min_pos_err.min(pos_err);
        }
        let input = limits.saturate(out.input);
        if k == n {
            fin.pos_err = pos_err;
            fin.e_norm = out.e.norm();
            fin.gamma = gamma;
            fin.gamma_dot = gamma_dot;
            fin.v = input.thrust;
            fin.yaw = euler_zyx(&state.attitude).yaw;
            break;
        }
        state = rk4_step(&model, &state, &input, DT);
        match timing {
            Timing::PathFollowing => advance_gamma(&mut gamma, &mut gamma_dot, out.gamma_ddot),
            Timing::Tracking => gamma = gamma0 + v_d * ((k + 1) as f64 * DT),
        }
    }
    fin
}

// ------------------------------------------------------------------ unicycle

fn thesis_unicycle_gains(epsilon: [f64; 2]) -> UnicycleGains {
    UnicycleGains {
        ke: [10.0, 10.0],
        kgamma: 10.0,
        epsilon,
    }
}

fn thesis_circle2() -> Path2 {
    Path2::circle(Vector2::zeros(), 10.0, 10.0, 0.0).unwrap()
}

fn thesis_unicycle_limits() -> UnicycleLimits {
    UnicycleLimits::new(Some(2.0), Some(1.57)).unwrap()
}

/// MATH.md §8 `unicycle_pf`: settles at |ε| from the path, γ̇ → v_d, in reverse for ε₁ < 0.
fn check_unicycle_pf(epsilon: [f64; 2], limits: UnicycleLimits) -> Final {
    let fin = run_unicycle(
        thesis_unicycle_gains(epsilon),
        limits,
        &thesis_circle2(),
        UnicycleState::default(),
        Run::path_following(60.0),
    );
    let eps_norm = Vector2::from(epsilon).norm();
    assert!(
        (fin.pos_err - eps_norm).abs() < 1e-3,
        "settles at |ε| = {eps_norm} from p_d(γ): {fin:?}"
    );
    assert!(fin.e_norm < 1e-3, "{fin:?}");
    assert!((fin.gamma_dot - 1.0).abs() < 1e-3, "γ̇ → v_d: {fin:?}");
    // The offset point moves at 1 m/s on a 10 m circle; the axle, 0.5 m away, at ~1 m/s.
    if epsilon[0] < 0.0 {
        assert!(fin.v < -0.9, "ε₁ < 0 drives in reverse: {fin:?}");
    } else {
        assert!(fin.v > 0.9, "ε₁ > 0 drives forward: {fin:?}");
    }
    fin
}

#[test]
fn unicycle_thesis_circle_unsaturated_reverse() {
    let fin = check_unicycle_pf([-0.5, 0.0], UnicycleLimits::UNLIMITED);
    // Unsaturated, the sampled closed loop keeps V̇ ≤ 0 up to the ZOH's O(dt²) effect.
    assert!(fin.max_v_increase < 1e-9, "{fin:?}");
}

#[test]
fn unicycle_thesis_circle_saturated_reverse() {
    check_unicycle_pf([-0.5, 0.0], thesis_unicycle_limits());
}

#[test]
fn unicycle_thesis_circle_unsaturated_forward() {
    check_unicycle_pf([0.5, 0.0], UnicycleLimits::UNLIMITED);
}

#[test]
fn unicycle_thesis_circle_saturated_forward_with_lateral_offset() {
    check_unicycle_pf([0.5, 0.2], thesis_unicycle_limits());
}

#[test]
fn unicycle_tracking_follows_the_clock() {
    let path = thesis_circle2();
    let gamma0 = 3.0;
    let fin = run_unicycle(
        thesis_unicycle_gains([0.5, 0.0]),
        thesis_unicycle_limits(),
        &path,
        UnicycleState::default(),
        Run::tracking(gamma0, 60.0),
    );
    assert!(
        (fin.gamma - (gamma0 + 60.0)).abs() < 1e-9,
        "γ = γ₀ + v_d t: {fin:?}"
    );
    assert_eq!(fin.gamma_dot, 1.0);
    assert!(fin.e_norm < 1e-3, "{fin:?}");
    assert!(
        (fin.late_max_pos_err - 0.5).abs() < 1e-3 && (fin.late_min_pos_err - 0.5).abs() < 1e-3,
        "follows p_d(γ₀ + v_d t) at |ε|: {fin:?}"
    );
}

// ------------------------------------------------------------------ quadrotor

fn thesis_quadrotor_gains(yaw: f64) -> QuadrotorGains {
    QuadrotorGains {
        ke: 5.0,
        kphi: 0.1,
        kgamma: 10.0,
        kpsi: 5.0,
        delta: Vector3::new(0.0, 0.0, 0.5),
        yaw,
    }
}

fn thesis_circle3() -> Path3 {
    Path3::circle(Vector3::new(0.0, 0.0, -5.0), 10.0, 10.0, 0.0).unwrap()
}

fn thesis_quadrotor_limits() -> QuadrotorLimits {
    QuadrotorLimits::symmetric(20.0, 1.57).unwrap()
}

/// |δ| / (k_e + 1/k_Φ) = 0.5 / 15 (MATH.md §4).
const BALL: f64 = 0.5 / 15.0;

fn angle_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * std::f64::consts::PI);
    d.min(2.0 * std::f64::consts::PI - d)
}

/// MATH.md §8 `quad_pf` (and variants of ψ_d).
fn check_quadrotor_pf(yaw: f64, limits: QuadrotorLimits) -> Final {
    let fin = run_quadrotor(
        thesis_quadrotor_gains(yaw),
        limits,
        &thesis_circle3(),
        QuadrotorState::at_rest(Vector3::zeros(), 0.0),
        Run::path_following(80.0),
    );
    assert!(
        (fin.pos_err - BALL).abs() < 1e-3,
        "settles at |δ|/(k_e + 1/k_Φ) = {BALL}: {fin:?}"
    );
    assert!(
        (fin.late_max_pos_err - BALL).abs() < 1e-3 && (fin.late_min_pos_err - BALL).abs() < 1e-3,
        "{fin:?}"
    );
    assert!((fin.gamma_dot - 1.0).abs() < 1e-3, "γ̇ → v_d: {fin:?}");
    assert!(
        angle_difference(fin.yaw, yaw) < 1e-3,
        "ψ → ψ_d = {yaw}: {fin:?}"
    );
    assert!(fin.max_orthonormality_error < 1e-9, "{fin:?}");
    fin
}

#[test]
fn quadrotor_thesis_circle_unsaturated() {
    check_quadrotor_pf(0.0, QuadrotorLimits::UNLIMITED);
}

#[test]
fn quadrotor_thesis_circle_saturated() {
    let fin = check_quadrotor_pf(0.0, thesis_quadrotor_limits());
    // Hovering on a gentle circle needs about m g.
    assert!((fin.v - 0.65 * 9.81).abs() < 0.1, "{fin:?}");
}

#[test]
fn quadrotor_regulates_a_nonzero_yaw() {
    check_quadrotor_pf(1.0, thesis_quadrotor_limits());
    check_quadrotor_pf(-2.5, QuadrotorLimits::UNLIMITED);
}

#[test]
fn quadrotor_yaw_set_point_across_the_wrap() {
    // ψ_d = 3.0 + 2π: used modulo 2π; the shortest turn from ψ = 0 is through ±π.
    check_quadrotor_pf(3.0 + 2.0 * std::f64::consts::PI, thesis_quadrotor_limits());
}

#[test]
fn quadrotor_tracking_follows_the_clock() {
    let gamma0 = 2.0;
    let fin = run_quadrotor(
        thesis_quadrotor_gains(0.0),
        thesis_quadrotor_limits(),
        &thesis_circle3(),
        QuadrotorState::at_rest(Vector3::zeros(), 0.0),
        Run::tracking(gamma0, 80.0),
    );
    assert!((fin.gamma - (gamma0 + 80.0)).abs() < 1e-9, "{fin:?}");
    assert!(
        (fin.late_max_pos_err - BALL).abs() < 1e-3 && (fin.late_min_pos_err - BALL).abs() < 1e-3,
        "follows p_d(γ₀ + v_d t) within the ball: {fin:?}"
    );
}

#[test]
fn quadrotor_follows_a_helix_and_a_line() {
    // Other kinds in 3-D, unsaturated, with a δ off the z axis (B ζ = b stays exact).
    let mut gains = thesis_quadrotor_gains(0.0);
    gains.delta = Vector3::new(0.1, -0.1, 0.5);
    let ball = gains.delta.norm() / (gains.ke + 1.0 / gains.kphi);
    let helix = Path3::helix(Vector3::new(0.0, 0.0, -5.0), 10.0, 10.0, 0.5, 0.0).unwrap();
    let line = Path3::line(Vector3::new(0.0, 0.0, -5.0), Vector3::new(0.6, 0.8, 0.0)).unwrap();
    for path in [helix, line] {
        let fin = run_quadrotor(
            gains,
            QuadrotorLimits::UNLIMITED,
            &path,
            QuadrotorState::at_rest(Vector3::zeros(), 0.0),
            Run::path_following(80.0),
        );
        // Inside the ball e, Φ ≠ 0, so z settles at (eᵀt₁ + Φᵀc)/k_γ: small, not zero,
        // once δ and the path break the circle's symmetry.
        assert!((fin.gamma_dot - 1.0).abs() < 1e-2, "{path:?}: {fin:?}");
        assert!(fin.pos_err < 2.0 * ball, "{path:?}: {fin:?} (ball {ball})");
    }
}
