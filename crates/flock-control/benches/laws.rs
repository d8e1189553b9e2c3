//! Throughput of the path-following laws: one call per agent (ns/call).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use flock_control::{
    Path2, Path3, QuadrotorController, QuadrotorGains, SpeedAssignment, Timing, UnicycleController,
    UnicycleGains,
};
use flock_dynamics::{QuadrotorState, UnicycleState, rotation_from_euler_zyx};
use nalgebra::{Vector2, Vector3};
use std::hint::black_box;

/// Agents per iteration: a batch of distinct states, so the measurement is
/// throughput over independent calls (as in a simulation step), not the
/// latency of one dependent chain.
const BATCH: usize = 1024;

fn unicycle(c: &mut Criterion) {
    let law = UnicycleController::new(
        UnicycleGains {
            ke: [3.0, 3.0],
            kgamma: 10.0,
            epsilon: [-0.5, 0.0],
        },
        Timing::PathFollowing,
    )
    .unwrap();
    let path = Path2::circle(Vector2::zeros(), 15.0, 15.0, 0.0).unwrap();
    let states: Vec<(UnicycleState, f64, f64)> = (0..BATCH)
        .map(|i| {
            let a = i as f64 * 0.01;
            (
                UnicycleState {
                    x: 15.0 * a.sin() + 0.3,
                    y: 15.0 * a.cos() - 0.2,
                    theta: a + 1.0,
                },
                a * 15.0,
                0.7 + 1e-4 * i as f64,
            )
        })
        .collect();
    let speed = SpeedAssignment {
        v_d: 0.75,
        v_d_dot: 0.01,
    };
    let mut group = c.benchmark_group("control");
    group.throughput(Throughput::Elements(BATCH as u64));
    group.bench_function("unicycle_law", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (s, g, gd) in &states {
                let out = law.control(black_box(s), &path, *g, *gd, speed);
                acc += out.input.v + out.input.omega + out.gamma_ddot;
            }
            black_box(acc)
        })
    });
    let gains = QuadrotorGains {
        ke: 5.0,
        kphi: 0.1,
        kgamma: 10.0,
        kpsi: 5.0,
        delta: Vector3::new(0.0, 0.0, 0.5),
        yaw: 0.0,
    };
    let law = QuadrotorController::new(gains, 0.65, 9.81, Timing::PathFollowing).unwrap();
    let path = Path3::circle(Vector3::new(0.0, 0.0, -5.0), 20.0, 20.0, 0.0).unwrap();
    let states: Vec<(QuadrotorState, f64, f64)> = (0..BATCH)
        .map(|i| {
            let a = i as f64 * 0.01;
            let state = QuadrotorState {
                position: Vector3::new(20.0 * a.sin(), 20.0 * a.cos(), -4.8),
                attitude: rotation_from_euler_zyx(0.05 * a.sin(), -0.04 * a.cos(), a),
                velocity: Vector3::new(0.7, 0.05, -0.01),
            };
            (state, a * 20.0, 0.75)
        })
        .collect();
    group.bench_function("quadrotor_law", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (s, g, gd) in &states {
                let out = law.control(black_box(s), &path, *g, *gd, speed);
                acc += out.input.thrust + out.input.omega.x + out.input.omega.z + out.gamma_ddot;
            }
            black_box(acc)
        })
    });
    group.finish();
}

criterion_group!(benches, unicycle);
criterion_main!(benches);
