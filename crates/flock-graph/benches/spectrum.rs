//! λ₂ through faer's dense symmetric eigensolver, against nalgebra's for the
//! tiny Laplacians of the thesis (the question the foundation issue asked:
//! is nalgebra faster for tiny matrices?), and `L x` without forming `L`.
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use flock_graph::{Graph, Weighting};
use std::hint::black_box;

fn spectrum(c: &mut Criterion) {
    let mut group = c.benchmark_group("lambda2");
    for n in [6usize, 50, 200] {
        let w = Graph::line(n)
            .unwrap()
            .weighted(Weighting::Degree, 1.0)
            .unwrap();
        group.bench_with_input(BenchmarkId::new("faer", n), &n, |b, _| {
            b.iter(|| black_box(&w).algebraic_connectivity().unwrap())
        });
        // The same symmetrised matrix through nalgebra.
        let d = Graph::line(n).unwrap().degrees();
        let a = Graph::line(n).unwrap();
        let s = nalgebra::DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                1.0
            } else {
                -a.weight(i, j) / (d[i] * d[j]).sqrt()
            }
        });
        group.bench_with_input(BenchmarkId::new("nalgebra", n), &n, |b, _| {
            b.iter(|| {
                let mut values = black_box(&s).clone().symmetric_eigenvalues();
                values.as_mut_slice().sort_by(f64::total_cmp);
                values[1]
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("apply_laplacian");
    for n in [1_000usize, 100_000] {
        let g = Graph::ring(n).unwrap();
        let x: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let mut y = vec![0.0; n];
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("ring", n), &n, |b, _| {
            b.iter(|| g.apply_laplacian(black_box(&x), &mut y).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, spectrum);
criterion_main!(benches);
