//! Two thesis quadrotors flying head-on along one line: without the safety layer they
//! collide, with it they stay at least `d_safe` apart and then return to their paths.
//! Closed loop with the flock-dynamics plant and the flock-control law (MATH.md §6
//! conventions: dt = 1 ms, the law sampled once per step, inputs held, γ exact).
//!
//! Run with `--nocapture` to see the measured numbers.

#![allow(clippy::unwrap_used, clippy::print_stderr)]

use flock_control::{
    Path, Path3, QuadrotorController, QuadrotorGains, SpeedAssignment, Timing, VelocityCorrection,
};
use flock_dynamics::{
    Drag, Inertia, Quadrotor, QuadrotorLimits, QuadrotorState, Realism, RigidQuadrotor,
    RigidQuadrotorState, RotorDynamics, rk4_step,
};
use flock_safety::{CorrectionShaper, GroundBarrier, SafetyLayer, SafetyParams, SafetySummary};
use nalgebra::Vector3;

const DT: f64 = 1e-3;
const D_SAFE: f64 = 1.0;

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

#[derive(Debug)]
struct Outcome {
    summary: SafetySummary,
    /// Final |p − p_d(γ)| of each drone and their final γ̇.
    final_errors: [f64; 2],
    final_gamma_dots: [f64; 2],
    /// Largest |Δ| of the shaped correction, and whether it was exactly zero at the end.
    max_correction: f64,
    corrections_cleared: bool,
    /// Steps during which some filter was active.
    active_steps: usize,
    min_altitude: f64,
}

/// Drone 0 flies north along y = 0, drone 1 south along y = `lateral`, both at z = −5,
/// starting 30 m apart at rest (hovering), v_d = 1 m/s, for `duration` s.
fn head_on(
    lateral: f64,
    layer: Option<(SafetyParams, f64)>,
    realism: Realism,
    duration: f64,
) -> Outcome {
    let paths = [
        Path3::line(Vector3::new(-15.0, 0.0, -5.0), Vector3::new(1.0, 0.0, 0.0)).unwrap(),
        Path3::line(
            Vector3::new(15.0, lateral, -5.0),
            Vector3::new(-1.0, 0.0, 0.0),
        )
        .unwrap(),
    ];
    fly(paths, [1.0, 1.0], layer, realism, duration)
}

/// Two drones on `paths` with constant speed assignments `v_d`, starting at rest
/// (hovering) at `p_d(0)`.
fn fly(
    paths: [Path3; 2],
    v_d: [f64; 2],
    layer: Option<(SafetyParams, f64)>,
    realism: Realism,
    duration: f64,
) -> Outcome {
    let (mass, gravity) = (0.65, 9.81);
    let ctrl =
        QuadrotorController::new(thesis_gains(), mass, gravity, Timing::PathFollowing).unwrap();
    let model = RigidQuadrotor::new(Quadrotor::new(mass, gravity).unwrap(), realism);
    let limits = QuadrotorLimits::symmetric(20.0, 1.57).unwrap();
    let mut states = paths.map(|p| {
        RigidQuadrotorState::new(
            QuadrotorState::at_rest(p.sample(0.0).p, 0.0),
            mass * gravity,
        )
    });
    let (mut gamma, mut gamma_dot) = ([0.0; 2], [0.0; 2]);
    let mut corrections = [Vector3::zeros(); 2];
    let mut safety = layer.map(|(params, rate)| {
        (
            SafetyLayer::new(params).unwrap(),
            CorrectionShaper::new(rate).unwrap(),
        )
    });
    // Metrics through a grid too (its radius bounds the reported distance).
    let mut metrics = SafetyLayer::new(SafetyParams {
        radius: 50.0,
        ..SafetyParams::new(D_SAFE, 1.0, 1.0).unwrap()
    })
    .unwrap();
    let mut outcome = Outcome {
        summary: SafetySummary::default(),
        final_errors: [0.0; 2],
        final_gamma_dots: [0.0; 2],
        max_correction: 0.0,
        corrections_cleared: false,
        active_steps: 0,
        min_altitude: f64::INFINITY,
    };
    let n = (duration / DT).round() as usize;
    for k in 0..n {
        let positions = states.map(|s| s.base.position);
        metrics.update(&positions).unwrap();
        outcome.summary.record(k as u64, &metrics.metrics());
        // Targets Δ* from the filter (the shaper's state Δ is `corrections`).
        let mut targets = [Vector3::zeros(); 2];
        if let Some((layer, _)) = &mut safety {
            layer.update(&positions).unwrap();
            let mut active = false;
            for i in 0..2 {
                // Free velocity: the actual inertial velocity minus the current correction.
                let nominal = states[i].base.inertial_velocity() - corrections[i];
                let filtered = layer.filter_agent(i, nominal);
                targets[i] = filtered.correction;
                active |= filtered.is_active();
            }
            outcome.active_steps += usize::from(active);
        }
        for i in 0..2 {
            let command = match &safety {
                Some((_, shaper)) => shaper.command(corrections[i], targets[i]),
                None => VelocityCorrection::ZERO,
            };
            let speed = SpeedAssignment::constant(v_d[i]);
            let out = ctrl.control_corrected(
                &states[i].base,
                &paths[i],
                gamma[i],
                gamma_dot[i],
                speed,
                command,
            );
            let input = limits.saturate(out.input);
            states[i] = rk4_step(&model, &states[i], &input, DT);
            gamma[i] += DT * gamma_dot[i] + 0.5 * DT * DT * out.gamma_ddot;
            gamma_dot[i] += DT * out.gamma_ddot;
            if let Some((_, shaper)) = &safety {
                corrections[i] = shaper.advance(&command, targets[i], DT);
            }
            outcome.max_correction = outcome.max_correction.max(corrections[i].norm());
            outcome.min_altitude = outcome.min_altitude.min(-states[i].base.position.z);
            assert!(states[i].is_finite());
        }
    }
    for i in 0..2 {
        outcome.final_errors[i] = (states[i].base.position - paths[i].sample(gamma[i]).p).norm();
        outcome.final_gamma_dots[i] = gamma_dot[i];
    }
    outcome.corrections_cleared = corrections == [Vector3::zeros(); 2];
    outcome
}

/// α = 1 /s, speeds up to 3 m/s, swerve ½ (the default), a 0.5 m minimum altitude for good measure.
fn layer_params() -> SafetyParams {
    SafetyParams {
        ground: Some(GroundBarrier {
            min_altitude: 0.5,
            alpha: 1.0,
        }),
        ..SafetyParams::new(D_SAFE, 1.0, 3.0).unwrap()
    }
}

/// The correction shaper's rate λ (1/s).
const RATE: f64 = 10.0;

#[test]
fn head_on_drones_collide_without_the_layer_and_not_with_it() {
    let lateral = 0.3;
    let without = head_on(lateral, None, Realism::NONE, 60.0);
    eprintln!("without the layer: {without:?}");
    assert!(without.summary.min_distance < 0.5 * D_SAFE, "{without:?}");
    assert!(without.summary.violating_steps > 100);

    let with = head_on(lateral, Some((layer_params(), RATE)), Realism::NONE, 60.0);
    eprintln!("with the layer: {with:?}");
    assert!(with.summary.min_distance >= D_SAFE, "{with:?}");
    assert_eq!(with.summary.violations, 0);
    assert!(with.active_steps > 100);
    // Control is handed back: both drones are back on their paths (the thesis ball),
    // at speed, and the correction has decayed to exactly zero.
    for i in 0..2 {
        assert!(with.final_errors[i] < 0.05, "{with:?}");
        assert!((with.final_gamma_dots[i] - 1.0).abs() < 1e-2, "{with:?}");
    }
    assert!(with.corrections_cleared, "{with:?}");
}

#[test]
fn head_on_with_drag_and_inner_loop() {
    let without = head_on(0.3, None, realistic(), 60.0);
    eprintln!("realistic, without the layer: {without:?}");
    assert!(without.summary.min_distance < 0.5 * D_SAFE, "{without:?}");
    let with = head_on(0.3, Some((layer_params(), RATE)), realistic(), 60.0);
    eprintln!("realistic, with the layer: {with:?}");
    assert!(with.summary.min_distance >= D_SAFE, "{with:?}");
    assert!(with.corrections_cleared, "{with:?}");
    for i in 0..2 {
        assert!(with.final_errors[i] < 0.05, "{with:?}");
    }
}

#[test]
fn exactly_symmetric_head_on_stays_safe() {
    // No lateral offset: the classic CBF deadlock geometry. The swerve bias turns both
    // drones to their right; they pass and return to their paths.
    for realism in [Realism::NONE, realistic()] {
        let with = head_on(0.0, Some((layer_params(), RATE)), realism, 60.0);
        eprintln!("symmetric, with the layer: {with:?}");
        assert!(with.summary.min_distance >= D_SAFE, "{with:?}");
        assert!(with.corrections_cleared, "{with:?}");
        for i in 0..2 {
            assert!(with.final_errors[i] < 0.05, "{with:?}");
        }
    }
}

#[test]
fn opposite_circles_cross_safely_and_return_to_their_paths() {
    // One circle (r 10, ρ 10, z −5), flown in opposite directions (v_d = ±1) from
    // opposite points: the drones meet head-on every ~31 s (at ~16 s and ~47 s
    // here); 23 s after the second meeting both are back on their paths.
    let centre = Vector3::new(0.0, 0.0, -5.0);
    let paths = [
        Path3::circle(centre, 10.0, 10.0, 0.0).unwrap(),
        Path3::circle(centre, 10.0, 10.0, std::f64::consts::PI).unwrap(),
    ];
    let without = fly(paths, [1.0, -1.0], None, Realism::NONE, 70.0);
    eprintln!("opposite circles, without the layer: {without:?}");
    assert!(without.summary.min_distance < 0.5 * D_SAFE, "{without:?}");
    let with = fly(
        paths,
        [1.0, -1.0],
        Some((layer_params(), RATE)),
        Realism::NONE,
        70.0,
    );
    eprintln!("opposite circles, with the layer: {with:?}");
    assert!(with.summary.min_distance >= D_SAFE, "{with:?}");
    assert!(with.active_steps > 100);
    for i in 0..2 {
        assert!(with.final_errors[i] < 0.05, "{with:?}");
        assert!(
            (with.final_gamma_dots[i].abs() - 1.0).abs() < 1e-2,
            "{with:?}"
        );
    }
}

/// Drag, the PI rate loop with a 50 ms thrust lag, and the ground.
fn realistic() -> Realism {
    Realism {
        drag: Some(
            Drag::new(
                Vector3::new(0.25, 0.25, 0.3),
                Vector3::new(0.03, 0.03, 0.05),
            )
            .unwrap(),
        ),
        rotation: Some(
            RotorDynamics::new(
                Inertia::diagonal(7.5e-3, 7.5e-3, 1.3e-2).unwrap(),
                20.0,
                100.0,
                Some(0.05),
            )
            .unwrap(),
        ),
        ground: true,
    }
}

/// Two unicycles head-on along one line (ε = (0.5, 0), driving forward), filtering the
/// velocity of their offset points, which the law assigns exactly (no shaper needed).
/// The centres stay `|ε|` from their offset points, so keeping the points
/// `d + 2|ε|` apart keeps the centres `d` apart.
fn unicycles_head_on(layer: bool) -> (f64, f64, [f64; 2]) {
    use flock_control::{Path2, UnicycleController, UnicycleGains};
    use flock_dynamics::{Unicycle, UnicycleLimits, UnicycleState};
    use nalgebra::Vector2;
    let gains = UnicycleGains {
        ke: [3.0, 3.0],
        kgamma: 10.0,
        epsilon: [0.5, 0.0],
    };
    let ctrl = UnicycleController::new(gains, Timing::PathFollowing).unwrap();
    let limits = UnicycleLimits::new(Some(2.0), Some(1.57)).unwrap();
    let paths = [
        Path2::line(Vector2::new(-15.0, 0.0), Vector2::new(1.0, 0.0)).unwrap(),
        Path2::line(Vector2::new(15.0, 0.0), Vector2::new(-1.0, 0.0)).unwrap(),
    ];
    let mut states = [
        UnicycleState {
            x: -15.5,
            y: 0.0,
            theta: 0.0,
        },
        UnicycleState {
            x: 15.5,
            y: 0.0,
            theta: std::f64::consts::PI,
        },
    ];
    let params = SafetyParams::new(D_SAFE + 1.0, 1.0, 3.0).unwrap();
    let mut safety = SafetyLayer::new(params).unwrap();
    let speed = SpeedAssignment::constant(1.0);
    let (mut gamma, mut gamma_dot) = ([0.0; 2], [0.0; 2]);
    let mut min_centres = f64::INFINITY;
    let mut min_points = f64::INFINITY;
    let lift = |v: Vector2<f64>| Vector3::new(v.x, v.y, 0.0);
    for _ in 0..60_000 {
        let points = [0, 1].map(|i| lift(ctrl.offset_point(&states[i])));
        safety.update(&points).unwrap();
        let centres = (Vector2::new(states[0].x, states[0].y)
            - Vector2::new(states[1].x, states[1].y))
        .norm();
        min_centres = min_centres.min(centres);
        min_points = min_points.min(safety.metrics().min_distance);
        for i in 0..2 {
            let nominal_out = ctrl.control(&states[i], &paths[i], gamma[i], gamma_dot[i], speed);
            let correction = if layer {
                let nominal = ctrl.offset_point_velocity(&states[i], &nominal_out.input);
                let c = safety.filter_agent(i, lift(nominal)).correction;
                Vector2::new(c.x, c.y)
            } else {
                Vector2::zeros()
            };
            let out = ctrl.control_corrected(
                &states[i],
                &paths[i],
                gamma[i],
                gamma_dot[i],
                speed,
                correction,
            );
            states[i] = Unicycle.step_with_trig(
                &states[i],
                states[i].theta.sin_cos(),
                &limits.saturate(out.input),
                DT,
            );
            gamma[i] += DT * gamma_dot[i] + 0.5 * DT * DT * out.gamma_ddot;
            gamma_dot[i] += DT * out.gamma_ddot;
        }
    }
    let errors =
        [0, 1].map(|i| (ctrl.offset_point(&states[i]) - paths[i].sample(gamma[i]).p).norm());
    (min_centres, min_points, errors)
}

#[test]
fn unicycles_head_on_keep_their_distance() {
    let (without, _, _) = unicycles_head_on(false);
    let (with, points, errors) = unicycles_head_on(true);
    eprintln!(
        "unicycles: min centre distance {without} without, {with} with the layer \
         (offset points {points}, d_safe {}); final offset-point errors {errors:?}",
        D_SAFE + 1.0
    );
    assert!(without < 0.5 * D_SAFE);
    assert!(with >= D_SAFE, "{with}");
    // Kinematic: the barrier holds to the sampling error.
    assert!(points >= (D_SAFE + 1.0) * (1.0 - 1e-3), "{points}");
    assert!(errors.iter().all(|e| *e < 0.01), "{errors:?}");
}
