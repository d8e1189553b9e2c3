//! Cost per agent-step of the opt-in physics against the thesis quadrotor step:
//! `Quadrotor` (closed-form RK4), `RigidQuadrotor` with nothing added (the same
//! step), with drag only, and with drag, PI rate loop, thrust lag and ground
//! (textbook RK4 on all 22 states).
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use flock_dynamics::{
    Drag, Inertia, Model, Quadrotor, QuadrotorInput, QuadrotorState, Realism, RigidQuadrotor,
    RigidQuadrotorState, RotorDynamics, rotation_from_euler_zyx,
};
use nalgebra::Vector3;

/// Independent agents per iteration (throughput, not one dependent chain).
const BATCH: usize = 1024;

fn batch() -> Vec<(RigidQuadrotorState, QuadrotorInput)> {
    (0..BATCH)
        .map(|i| {
            let a = i as f64 * 0.01;
            let base = QuadrotorState {
                position: Vector3::new(20.0 * a.sin(), 20.0 * a.cos(), -5.0),
                attitude: rotation_from_euler_zyx(0.05 * a.sin(), -0.04 * a.cos(), a),
                velocity: Vector3::new(0.7, 0.05, -0.01),
            };
            let mut state = RigidQuadrotorState::new(base, 6.4);
            state.omega = Vector3::new(0.01, -0.02, 0.03 * a.cos());
            let input = QuadrotorInput {
                thrust: 6.4 + 0.1 * a.sin(),
                omega: Vector3::new(0.02 * a.cos(), -0.03, 0.05),
            };
            (state, input)
        })
        .collect()
}

fn rigid(c: &mut Criterion) {
    let quad = Quadrotor::new(0.65, 9.81).unwrap();
    let drag = Drag::new(
        Vector3::new(0.25, 0.25, 0.3),
        Vector3::new(0.03, 0.03, 0.05),
    )
    .unwrap();
    let rotation = RotorDynamics::new(
        Inertia::diagonal(7.5e-3, 7.5e-3, 1.3e-2).unwrap(),
        20.0,
        100.0,
        Some(0.05),
    )
    .unwrap();
    let models = [
        ("rigid_none", Realism::NONE),
        (
            "rigid_drag",
            Realism {
                drag: Some(drag),
                ..Realism::NONE
            },
        ),
        (
            "rigid_full",
            Realism {
                drag: Some(drag),
                rotation: Some(rotation),
                ground: true,
            },
        ),
    ];
    let states = batch();
    let dt = 1e-3;
    let mut group = c.benchmark_group("dynamics");
    group
        .throughput(Throughput::Elements(BATCH as u64))
        .sample_size(30)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    group.bench_function("quadrotor_step", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (s, u) in &states {
                let next = quad.step(black_box(&s.base), u, dt);
                acc += next.position.x + next.attitude[(0, 0)] + next.velocity.z;
            }
            black_box(acc)
        })
    });
    for (name, realism) in models {
        let model = RigidQuadrotor::new(quad, realism);
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for (s, u) in &states {
                    let next = model.step(black_box(s), u, dt);
                    acc += next.base.position.x + next.base.attitude[(0, 0)] + next.omega.z;
                }
                black_box(acc)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, rigid);
criterion_main!(benches);
