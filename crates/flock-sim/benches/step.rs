//! The full simulation step — every agent's law, the consensus exchange, the
//! RK4 vehicle step and the SO(3) upkeep — in agent-steps per second, and the
//! thesis's whole 6-drone, 80 s flight; and what the opt-in `[physics]` and
//! `[safety]` tables cost per agent-step (group `beyond`).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use flock_sim::generate::{FlockSpec, GraphKind, generate_scenario};
use flock_sim::{
    Safety, SafetyMode, Sample, Scenario, SimError, Simulation, VehicleKind, load_builtin,
};
use std::time::Duration;

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    for vehicle in [VehicleKind::Unicycle, VehicleKind::Quadrotor] {
        for n in [6usize, 1_000, 100_000] {
            // Long enough never to finish while measured.
            let spec = FlockSpec {
                duration: 1e5,
                log_interval: 1e5,
                graph: GraphKind::Ring,
                ..FlockSpec::new("bench", vehicle, n)
            };
            let scenario = generate_scenario(&spec).unwrap();
            let mut sim = Simulation::new(&scenario).unwrap();
            // Past the initial transient, into steady flight.
            for _ in 0..200 {
                sim.step().unwrap();
            }
            group.throughput(Throughput::Elements(n as u64));
            if n >= 100_000 {
                group
                    .sample_size(10)
                    .measurement_time(Duration::from_secs(8));
            } else {
                group
                    .sample_size(30)
                    .measurement_time(Duration::from_secs(4));
            }
            group.bench_function(BenchmarkId::new(vehicle.name(), n), |b| {
                b.iter(|| sim.step().unwrap())
            });
            if n >= 100_000 {
                // The same flock on two rayon workers (results are bit-identical).
                let mut sim = Simulation::new(&scenario).unwrap().with_threads(2).unwrap();
                for _ in 0..200 {
                    sim.step().unwrap();
                }
                let id = BenchmarkId::new(format!("{}_2threads", vehicle.name()), n);
                group.bench_function(id, |b| b.iter(|| sim.step().unwrap()));
            }
        }
    }
    group.finish();
}

fn thesis_flight(c: &mut Criterion) {
    let scenario = load_builtin("quad_cpf_levels").unwrap();
    let mut group = c.benchmark_group("flight");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(8));
    group.throughput(Throughput::Elements(
        (scenario.agents() * scenario.steps) as u64,
    ));
    group.bench_function("quad_cpf_levels_80s", |b| {
        b.iter(|| {
            let mut sim = Simulation::new(&scenario).unwrap();
            let mut rows = 0usize;
            sim.run(&mut |s: &Sample<'_>| -> Result<(), SimError> {
                rows += s.rows.len();
                Ok(())
            })
            .unwrap();
            rows
        })
    });
    group.finish();
}

/// The flocks of `step` (circles 2 m apart, ring graph) with the opt-in
/// tables: `physics` (quadrotors: drag, inertia with the PI rate loop, thrust
/// lag, ground), `safety_monitor` (separation measured only), `safety_idle`
/// (the filter on, d_safe = 1 m: no conflict, every filter call returns the
/// nominal velocity) and `safety_crowded` (d_safe = 2.5 m: every agent starts
/// closer than d_safe to its neighbours, every filter call is active).
fn beyond(c: &mut Criterion) {
    let mut group = c.benchmark_group("beyond");
    let physics = flock_sim::load_builtin("physics_flock").unwrap().physics;
    for vehicle in [VehicleKind::Unicycle, VehicleKind::Quadrotor] {
        for n in [1_000usize, 100_000] {
            let spec = FlockSpec {
                duration: 1e5,
                log_interval: 1e5,
                graph: GraphKind::Ring,
                ..FlockSpec::new("bench", vehicle, n)
            };
            let base = generate_scenario(&spec).unwrap();
            let mut variants: Vec<(&str, Scenario)> = Vec::new();
            if vehicle == VehicleKind::Quadrotor {
                let mut s = base.clone();
                s.physics = physics;
                variants.push(("physics", s));
            }
            let monitor = Safety {
                mode: SafetyMode::Monitor,
                ..Safety::new(1.0)
            };
            variants.push(("safety_monitor", base.clone().with_safety(monitor)));
            variants.push(("safety_idle", base.clone().with_safety(Safety::new(1.0))));
            if n <= 1_000 {
                variants.push(("safety_crowded", base.clone().with_safety(Safety::new(2.5))));
            }
            group.throughput(Throughput::Elements(n as u64));
            if n >= 100_000 {
                group
                    .sample_size(10)
                    .measurement_time(Duration::from_secs(8));
            } else {
                group
                    .sample_size(30)
                    .measurement_time(Duration::from_secs(4));
            }
            for (what, scenario) in variants {
                let mut sim = Simulation::new(&scenario).unwrap();
                for _ in 0..200 {
                    sim.step().unwrap();
                }
                let id = BenchmarkId::new(format!("{}_{what}", vehicle.name()), n);
                group.bench_function(id, |b| b.iter(|| sim.step().unwrap()));
            }
        }
    }
    group.finish();
}

criterion_group!(benches, step, thesis_flight, beyond);
criterion_main!(benches);
