//! Property tests of the Laplacian algebra.
#![allow(clippy::unwrap_used)]

use flock_graph::{Graph, Weighting};
use proptest::prelude::*;

/// A random undirected graph: `n` agents and a subset of the possible edges.
fn undirected() -> impl Strategy<Value = Graph> {
    (1usize..12).prop_flat_map(|n| {
        let pairs: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .collect();
        let m = pairs.len();
        (
            Just(n),
            Just(pairs),
            proptest::collection::vec(any::<bool>(), m),
            proptest::collection::vec(0.1f64..5.0, m),
        )
            .prop_map(|(n, pairs, keep, w)| {
                let mut arcs = Vec::new();
                for ((&(i, j), k), w) in pairs.iter().zip(keep).zip(w) {
                    if k {
                        arcs.push((i, j, w));
                        arcs.push((j, i, w));
                    }
                }
                Graph::from_weighted_arcs(n, &arcs).unwrap()
            })
    })
}

/// A random directed weighted graph.
fn directed() -> impl Strategy<Value = Graph> {
    (1usize..10).prop_flat_map(|n| {
        proptest::collection::vec(
            proptest::collection::vec(prop_oneof![Just(0.0), 0.1f64..4.0], n),
            n,
        )
        .prop_map(move |mut rows| {
            for (i, row) in rows.iter_mut().enumerate() {
                row[i] = 0.0;
            }
            Graph::from_adjacency(&rows).unwrap()
        })
    })
}

proptest! {
    #[test]
    fn laplacian_rows_sum_to_zero(g in directed()) {
        let l = g.laplacian_dense();
        for i in 0..g.agents() {
            let sum: f64 = (0..g.agents()).map(|j| l[(i, j)]).sum();
            prop_assert!(sum.abs() < 1e-12);
        }
    }

    #[test]
    fn undirected_laplacian_is_psd_with_one_zero_per_component(g in undirected()) {
        let l = g.laplacian_dense();
        let n = g.agents();
        for i in 0..n {
            for j in 0..n {
                prop_assert_eq!(l[(i, j)], l[(j, i)]);
            }
        }
        let values = g.real_laplacian_spectrum().unwrap().unwrap();
        let scale = values.last().copied().unwrap_or(1.0).max(1.0);
        prop_assert!(values.iter().all(|&v| v > -1e-10 * scale));
        let zeros = values.iter().filter(|v| v.abs() < 1e-9 * scale).count();
        prop_assert_eq!(zeros, g.components().len());
    }

    #[test]
    fn normalised_rows_sum_to_one_or_zero(g in directed()) {
        let w = g.normalized();
        for (i, d) in w.degrees().iter().enumerate() {
            let isolated = g.in_neighbours(i).count() == 0;
            let ok = if isolated { *d == 0.0 } else { (d - 1.0).abs() < 1e-12 };
            prop_assert!(ok, "row {} sums to {}", i, d);
        }
        prop_assert_eq!(w, g.weighted(Weighting::Degree, 1.0).unwrap());
    }

    #[test]
    fn degree_weights_of_undirected_graphs_have_real_nonnegative_spectra(g in undirected()) {
        let w = g.weighted(Weighting::Degree, 1.0).unwrap();
        let values = w.real_laplacian_spectrum().unwrap().unwrap();
        let general = w.laplacian_eigenvalues().unwrap().unwrap();
        prop_assert!(general.iter().all(|z| z.im.abs() < 1e-8));
        for (a, z) in values.iter().zip(&general) {
            prop_assert!((a - z.re).abs() < 1e-8, "{} vs {}", a, z.re);
        }
    }

    #[test]
    fn apply_laplacian_agrees_with_dense(g in directed(), seed in proptest::collection::vec(-10.0f64..10.0, 10)) {
        let n = g.agents();
        let x = &seed[..n];
        let mut y = vec![0.0; n];
        g.apply_laplacian(x, &mut y).unwrap();
        let l = g.laplacian_dense();
        for i in 0..n {
            let dense: f64 = (0..n).map(|j| l[(i, j)] * x[j]).sum();
            prop_assert!((y[i] - dense).abs() < 1e-10);
        }
    }

    #[test]
    fn cut_agents_split_the_graph(g in undirected()) {
        let before = g.components().len();
        let cuts = g.cut_agents();
        for v in 0..g.agents() {
            let after = g.components_without(Some(v)).len();
            // Removing a non-cut agent never increases the number of components
            // (it may remove an isolated agent's own component).
            prop_assert_eq!(cuts.contains(&v), after > before, "agent {}", v);
        }
    }
}
