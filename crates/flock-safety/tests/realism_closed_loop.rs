//! The thesis quadrotor law (flock-control, unchanged) flying the opt-in physics of
//! flock-dynamics: drag, rotational dynamics with an inner rate loop, thrust lag and the
//! ground. MATH.md §6 conventions: dt = 1 ms, the controller sampled once per step and its
//! inputs held, the virtual target integrated exactly.
//!
//! Run with `--nocapture` to see the measured numbers.

#![allow(clippy::unwrap_used, clippy::print_stderr)]

use flock_control::{Path, Path3, QuadrotorController, QuadrotorGains, SpeedAssignment, Timing};
use flock_dynamics::{
    Drag, Inertia, Model, QuadrotorLimits, Realism, RigidQuadrotor, RigidQuadrotorState,
    RotorDynamics, rk4_step,
};
use nalgebra::Vector3;

const DT: f64 = 1e-3;

fn thesis_gains() -> QuadrotorGains {
    QuadrotorGains {
        ke: 5.0,
        kphi: 0.1,
        kgamma: 10.0,
        kpsi: 5.0,
        delta: Vector3::new(0.0, 0.0, 0.5),
        yaw: 0.0,
    }
}

/// Illustrative values of the right order for a 0.65 kg quadrotor with 0.23 m arms.
fn inertia() -> Inertia {
    Inertia::diagonal(7.5e-3, 7.5e-3, 1.3e-2).unwrap()
}

fn drag() -> Drag {
    Drag::new(
        Vector3::new(0.25, 0.25, 0.3),
        Vector3::new(0.03, 0.03, 0.05),
    )
    .unwrap()
}

#[derive(Debug)]
struct Report {
    /// Mean and max of |p − p_d(γ)| over the last 10 s.
    late_mean_error: f64,
    late_max_error: f64,
    /// Its spread over the last 10 s (max − min).
    late_spread: f64,
    final_gamma_dot: f64,
    /// γ̇ 10 s before the end.
    gamma_dot_at_70: f64,
    /// Largest |ω_c − ω| over the last 10 s, and over the whole run (rad/s).
    late_rate_error: f64,
    max_rate_error: f64,
    /// Last time the position error was more than 0.1 m from its final value (s).
    settling_time: f64,
    /// Highest z reached (NED; ≤ 0 means never below ground).
    max_z: f64,
    max_orthonormality_error: f64,
}

/// quad_pf (MATH.md §8): circle r 10, ρ 10 at z = −5, start at rest at the origin (on
/// the ground), k_e 5, k_Φ 0.1, k_ψ 5, k_γ 10, δ = (0, 0, 0.5), m 0.65, T ∈ [0, 20],
/// |ω_i| ≤ 1.57, v_d = 1, 80 s.
fn quad_pf(realism: Realism) -> Report {
    let (mass, gravity) = (0.65, 9.81);
    let path = Path3::circle(Vector3::new(0.0, 0.0, -5.0), 10.0, 10.0, 0.0).unwrap();
    let ctrl =
        QuadrotorController::new(thesis_gains(), mass, gravity, Timing::PathFollowing).unwrap();
    let model = RigidQuadrotor::new(
        flock_dynamics::Quadrotor::new(mass, gravity).unwrap(),
        realism,
    );
    model.check_step(DT).unwrap();
    let limits = QuadrotorLimits::symmetric(20.0, 1.57).unwrap();
    let speed = SpeedAssignment::constant(1.0);
    let mut state = RigidQuadrotorState::at_rest(Vector3::zeros(), 0.0);
    let (mut gamma, mut gamma_dot) = (0.0, 0.0);
    let n = (80.0 / DT).round() as usize;
    let late = n - (10.0 / DT).round() as usize;
    let mut report = Report {
        late_mean_error: 0.0,
        late_max_error: 0.0,
        late_spread: 0.0,
        final_gamma_dot: 0.0,
        gamma_dot_at_70: 0.0,
        late_rate_error: 0.0,
        max_rate_error: 0.0,
        settling_time: 0.0,
        max_z: f64::NEG_INFINITY,
        max_orthonormality_error: 0.0,
    };
    let mut late_min = f64::INFINITY;
    let mut errors = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let out = ctrl.control(&state.base, &path, gamma, gamma_dot, speed);
        let input = limits.saturate(out.input);
        let err = (state.base.position - path.sample(gamma).p).norm();
        errors.push(err);
        report.max_rate_error = report
            .max_rate_error
            .max((input.omega - state.omega).amax());
        if k == late {
            report.gamma_dot_at_70 = gamma_dot;
        }
        if k >= late {
            report.late_mean_error += err / (n - late + 1) as f64;
            report.late_max_error = report.late_max_error.max(err);
            late_min = late_min.min(err);
            report.late_rate_error = report
                .late_rate_error
                .max((input.omega - state.omega).amax());
        }
        if k == n {
            break;
        }
        state = rk4_step(&model, &state, &input, DT);
        gamma += DT * gamma_dot + 0.5 * DT * DT * out.gamma_ddot;
        gamma_dot += DT * out.gamma_ddot;
        report.max_z = report.max_z.max(state.base.position.z);
        report.max_orthonormality_error = report
            .max_orthonormality_error
            .max(state.orthonormality_error());
        assert!(state.is_finite());
    }
    report.late_spread = report.late_max_error - late_min;
    report.final_gamma_dot = gamma_dot;
    let last = errors[n];
    report.settling_time = errors
        .iter()
        .rposition(|e| (e - last).abs() > 0.1)
        .map_or(0.0, |k| (k + 1) as f64 * DT);
    report
}

#[test]
fn thesis_law_converges_with_drag_and_inner_loop() {
    let baseline = quad_pf(Realism::NONE);
    eprintln!("thesis model: {baseline:?}");
    // MATH.md §4: |e| → |δ| / (k_e + 1/k_Φ) = 0.0333 m on the circle.
    assert!((baseline.late_mean_error - 0.5 / 15.0).abs() < 2e-3);

    // Linear drag (isotropic in the horizontal plane): a constant steady state.
    let linear = Drag::linear(Vector3::new(0.25, 0.25, 0.3)).unwrap();
    let p_loop = Realism {
        drag: Some(linear),
        rotation: Some(RotorDynamics::new(inertia(), 20.0, 0.0, None).unwrap()),
        ground: true,
    };
    let settled = quad_pf(p_loop);
    eprintln!("linear drag + P rate loop (20 rad/s) + ground: {settled:?}");
    // Per-axis quadratic drag as well: with ψ_d = 0 the velocity turns in the body
    // frame, so the drag (and the steady state) varies with the circle's period.
    let full = Realism {
        drag: Some(drag()),
        rotation: Some(RotorDynamics::new(inertia(), 20.0, 100.0, Some(0.05)).unwrap()),
        ground: true,
    };
    let periodic = quad_pf(full);
    eprintln!("linear + quadratic drag + PI rate loop + 50 ms thrust lag + ground: {periodic:?}");

    for (r, d, gamma_dot_drift) in [(&settled, linear, 1e-5), (&periodic, drag(), 5e-3)] {
        // Still converges: the error settles (flat over the last 10 s) to a ball only
        // slightly wider than the thesis's, and γ̇ settles too.
        assert!(r.late_mean_error < 1.5 * baseline.late_mean_error, "{r:?}");
        assert!(r.late_mean_error > baseline.late_mean_error, "{r:?}");
        assert!(r.late_spread < 0.1 * r.late_mean_error, "{r:?}");
        assert!(
            (r.final_gamma_dot - r.gamma_dot_at_70).abs() < gamma_dot_drift,
            "{r:?}"
        );
        // But the target runs slower than v_d: the unmodelled drag acceleration a
        // enters Φ̇, and along the path the balance −k_Φ Φ_t − k_e z − a = 0 with
        // Φ_t ≈ z gives z = γ̇ − v_d ≈ −a / (k_e + k_Φ). The drone flies at γ̇
        // (the innermost circle, r = ρ), its drag per unit mass at that speed:
        let s = r.final_gamma_dot;
        let a = (d.linear_coefficients().x * s + d.quadratic_coefficients().x * s * s) / 0.65;
        let predicted = 1.0 - a / (5.0 + 0.1);
        assert!(
            (r.final_gamma_dot - predicted).abs() < 0.15 * (1.0 - predicted),
            "γ̇ = {}, predicted {predicted}",
            r.final_gamma_dot
        );
        // Rates lag their commands by little once settled, and the ground held.
        assert!(r.late_rate_error < 1e-3, "{r:?}");
        assert!(r.max_z <= 0.0);
        assert!(r.max_orthonormality_error < 1e-9);
    }
    // The thesis run has no speed deficit.
    assert!((baseline.final_gamma_dot - 1.0).abs() < 1e-3);
}

#[test]
fn ground_start_is_the_thesis_start() {
    // The thesis drone lifts off at once (T saturates at 20 N > m g): the ground never
    // acts and the run is the thesis run bit for bit.
    let (mass, gravity) = (0.65, 9.81);
    let path = Path3::circle(Vector3::new(0.0, 0.0, -5.0), 10.0, 10.0, 0.0).unwrap();
    let ctrl =
        QuadrotorController::new(thesis_gains(), mass, gravity, Timing::PathFollowing).unwrap();
    let quad = flock_dynamics::Quadrotor::new(mass, gravity).unwrap();
    let grounded = RigidQuadrotor::new(
        quad,
        Realism {
            ground: true,
            ..Realism::NONE
        },
    );
    let limits = QuadrotorLimits::symmetric(20.0, 1.57).unwrap();
    let speed = SpeedAssignment::constant(1.0);
    let mut plain = flock_dynamics::QuadrotorState::at_rest(Vector3::zeros(), 0.0);
    let mut rigid = RigidQuadrotorState::at_rest(Vector3::zeros(), 0.0);
    let (mut g1, mut gd1, mut g2, mut gd2) = (0.0, 0.0, 0.0, 0.0);
    for _ in 0..20_000 {
        let a = ctrl.control(&plain, &path, g1, gd1, speed);
        let b = ctrl.control(&rigid.base, &path, g2, gd2, speed);
        plain = quad.step(&plain, &limits.saturate(a.input), DT);
        rigid = grounded.step(&rigid, &limits.saturate(b.input), DT);
        g1 += DT * gd1 + 0.5 * DT * DT * a.gamma_ddot;
        gd1 += DT * a.gamma_ddot;
        g2 += DT * gd2 + 0.5 * DT * DT * b.gamma_ddot;
        gd2 += DT * b.gamma_ddot;
        assert_eq!(plain, rigid.base);
        assert_eq!((g1, gd1), (g2, gd2));
    }
}
