//! Throughput of the speed assignment (MATH.md §5) per agent.
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use flock_consensus::speed_assignment;
use flock_graph::{Graph, Weighting};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("speed_assignment");
    let mut cases: Vec<(&str, usize, Graph)> = Vec::new();
    for n in [6usize, 1_000, 100_000] {
        cases.push(("ring", n, Graph::ring(n).unwrap()));
    }
    for n in [6usize, 1_000] {
        cases.push(("complete", n, Graph::complete(n).unwrap()));
    }
    for (name, n, graph) in cases {
        let w = graph.weighted(Weighting::Degree, 1.0).unwrap();
        let gamma: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let gamma_dot: Vec<f64> = (0..n)
            .map(|i| 0.75 + 0.01 * (i as f64 * 0.11).cos())
            .collect();
        let (mut v_d, mut v_d_dot) = (vec![0.0; n], vec![0.0; n]);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
            b.iter(|| {
                speed_assignment(
                    &w,
                    0.75,
                    black_box(&gamma),
                    black_box(&gamma_dot),
                    &mut v_d,
                    &mut v_d_dot,
                )
                .unwrap();
                black_box(v_d[0] + v_d_dot[n - 1])
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
