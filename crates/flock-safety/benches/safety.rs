//! Cost of the safety layer per agent-step: the grid rebuild, the filter of every
//! agent (rebuild included: what a step with the layer adds), and the separation
//! metrics (their own grid rebuild included), at 1,000 and 100,000 agents.
#![allow(missing_docs, clippy::unwrap_used, clippy::print_stderr)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use flock_safety::{Filtered, NeighbourGrid, SafetyLayer, SafetyParams, StepMetrics};
use nalgebra::Vector3;

/// d_safe 1 m, α 2 /s, speeds ≤ 2 m/s: interaction radius 2 + √5 = 4.24 m.
fn params() -> SafetyParams {
    SafetyParams::new(1.0, 2.0, 2.0).unwrap()
}

/// `n` agents on a cubic lattice of spacing 3.4 m, 8 layers deep, each jittered by up
/// to ±0.7 m per axis (so every pair starts at least 2 m = 2 d_safe apart, ~8
/// neighbours within the radius), with velocities up to ~1.7 m/s in random
/// directions (some towards a neighbour: active constraints). A fixed linear
/// congruential sequence: the same flock every run.
fn flock(n: usize) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    lattice(n, 3.4, 1.4)
}

/// `n` agents on a jittered cubic lattice (`spacing`, jitter up to ±`jitter`/2 per
/// axis), 8 layers deep, velocities up to ~1.7 m/s.
fn lattice(n: usize, spacing: f64, jitter: f64) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let layers = 8;
    let side = ((n as f64 / layers as f64).sqrt().ceil()) as usize;
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = move || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut positions = Vec::with_capacity(n);
    let mut velocities = Vec::with_capacity(n);
    for k in 0..n {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        let offset = Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5) * jitter;
        positions.push(Vector3::new(x as f64, y as f64, -2.0 - z as f64) * spacing + offset);
        velocities.push(Vector3::new(next() - 0.5, next() - 0.5, 0.2 * (next() - 0.5)) * 2.0);
    }
    (positions, velocities)
}

fn safety(c: &mut Criterion) {
    let mut group = c.benchmark_group("safety");
    group
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    for n in [1_000usize, 100_000] {
        let (positions, velocities) = flock(n);
        group.throughput(Throughput::Elements(n as u64));

        let mut grid = NeighbourGrid::new(params().radius).unwrap();
        grid.rebuild(&positions).unwrap();
        group.bench_with_input(BenchmarkId::new("grid_rebuild", n), &positions, |b, p| {
            b.iter(|| grid.rebuild(black_box(p)).unwrap())
        });

        let mut layer = SafetyLayer::new(params()).unwrap();
        let mut out = vec![Filtered::unchanged(Vector3::zeros()); n];
        layer.filter_all(&positions, &velocities, &mut out).unwrap();
        let active = out.iter().filter(|f| f.is_active()).count();
        let qp = out
            .iter()
            .filter(|f| matches!(f.status, flock_safety::FilterStatus::Solved(_)))
            .count();
        eprintln!("n = {n}: {active} agents with an active filter, {qp} of them by the QP");
        group.bench_with_input(BenchmarkId::new("layer_step", n), &n, |b, _| {
            b.iter(|| {
                layer
                    .filter_all(black_box(&positions), &velocities, &mut out)
                    .unwrap()
            })
        });

        // Crowded: spacing 2 m (jitter ±0.4 m, pairs ≥ 1.2 m apart), ~35 neighbours
        // within the radius and many constraints violated.
        let (crowded, crowded_velocities) = lattice(n, 2.0, 0.8);
        layer
            .filter_all(&crowded, &crowded_velocities, &mut out)
            .unwrap();
        let active = out.iter().filter(|f| f.is_active()).count();
        let qp = out
            .iter()
            .filter(|f| matches!(f.status, flock_safety::FilterStatus::Solved(_)))
            .count();
        eprintln!(
            "n = {n}, crowded: {active} agents with an active filter, {qp} of them by the QP"
        );
        group.bench_with_input(BenchmarkId::new("layer_step_crowded", n), &n, |b, _| {
            b.iter(|| {
                layer
                    .filter_all(black_box(&crowded), &crowded_velocities, &mut out)
                    .unwrap()
            })
        });

        // Separation metrics through a grid of radius 2 d_safe: the exact minimum
        // whenever it is below 2 m (the layer's own 4.24 m grid would do too, at the
        // price of more candidates).
        let mut near = NeighbourGrid::new(2.0).unwrap();
        near.rebuild(&positions).unwrap();
        eprintln!(
            "n = {n}: min distance {:.3} m",
            StepMetrics::measure(&near, 1.0).min_distance
        );
        group.bench_with_input(BenchmarkId::new("metrics", n), &n, |b, _| {
            b.iter(|| {
                near.rebuild(black_box(&positions)).unwrap();
                black_box(StepMetrics::measure(&near, 1.0))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, safety);
criterion_main!(benches);
