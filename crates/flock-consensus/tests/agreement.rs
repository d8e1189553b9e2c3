//! Convergence of the agreement protocol to its invariant values, on the
//! thesis's graphs and on random connected graphs.
#![allow(clippy::unwrap_used)]

use flock_consensus::agreement_step;
use flock_graph::{Graph, Weighting};
use proptest::prelude::*;

fn run(w: &Graph, x0: &[f64], dt: f64, seconds: f64) -> Vec<f64> {
    let mut x = x0.to_vec();
    let mut scratch = vec![0.0; x.len()];
    let steps = (seconds / dt).round() as usize;
    for _ in 0..steps {
        agreement_step(w, &mut x, dt, &mut scratch).unwrap();
    }
    x
}

fn spread(x: &[f64]) -> f64 {
    let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = x.iter().copied().fold(f64::INFINITY, f64::min);
    max - min
}

/// A random connected undirected graph: a random spanning tree plus extra edges.
fn connected() -> impl Strategy<Value = Graph> {
    (2usize..10).prop_flat_map(|n| {
        let parents = (1..n).map(|i| 0..i).collect::<Vec<_>>();
        let extra = proptest::collection::vec((0..n, 0..n), 0..n);
        (Just(n), parents, extra).prop_map(|(n, parents, extra)| {
            let mut edges: Vec<(usize, usize)> = parents
                .iter()
                .enumerate()
                .map(|(k, &p)| (k + 1, p))
                .collect();
            for (i, j) in extra {
                let (a, b) = (i.min(j), i.max(j));
                if a != b && !edges.iter().any(|&(x, y)| (x.min(y), x.max(y)) == (a, b)) {
                    edges.push((a, b));
                }
            }
            Graph::from_edges(n, &edges).unwrap()
        })
    })
}

#[test]
fn figure_2_5_graphs() {
    let x0 = [1.0, 2.0, 3.0];
    // (a) complete: the average.
    let a = Graph::complete(3)
        .unwrap()
        .weighted(Weighting::Unit, 1.0)
        .unwrap();
    assert!(
        run(&a, &x0, 0.01, 10.0)
            .iter()
            .all(|x| (x - 2.0).abs() < 1e-9)
    );
    // (b) directed cycle, balanced: the average too.
    let b = Graph::from_adjacency(&[[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]).unwrap();
    assert!(
        run(&b, &x0, 0.01, 20.0)
            .iter()
            .all(|x| (x - 2.0).abs() < 1e-6)
    );
    // (c) agents 2 and 3 follow agent 1, the root: its value.
    let c = Graph::from_adjacency(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]).unwrap();
    assert_eq!(c.spanning_tree_roots(), vec![0]);
    assert!(
        run(&c, &x0, 0.01, 20.0)
            .iter()
            .all(|x| (x - 1.0).abs() < 1e-6)
    );
}

#[test]
fn root_component_sets_the_value() {
    // Agents 1 and 2 talk to each other; 3 hears 2; 4 hears 3. The root
    // component {1, 2} agrees on its own average and the followers join it.
    let g = Graph::from_arcs(4, &[(0, 1), (1, 0), (2, 1), (3, 2)]).unwrap();
    assert_eq!(g.spanning_tree_roots(), vec![0, 1]);
    let x = run(&g, &[4.0, 0.0, -7.0, 10.0], 1e-3, 40.0);
    assert!(x.iter().all(|xi| (xi - 2.0).abs() < 1e-6), "{x:?}");
    // Without a spanning tree there is no common value.
    let two_leaders = Graph::from_arcs(3, &[(2, 0), (2, 1)]).unwrap();
    let x = run(&two_leaders, &[0.0, 1.0, 5.0], 1e-3, 40.0);
    assert!(spread(&x) > 0.99);
}

#[test]
fn disagreement_decays_at_lambda2() {
    for g in [
        Graph::line(5).unwrap(),
        Graph::ring(7).unwrap(),
        Graph::complete(4).unwrap(),
    ] {
        for weighting in [Weighting::Unit, Weighting::Degree] {
            let w = g.weighted(weighting, 1.0).unwrap();
            let lambda2 = w.algebraic_connectivity().unwrap().unwrap();
            let dt = 1e-4;
            let x0: Vec<f64> = (0..g.agents())
                .map(|i| ((i * 7919) % 13) as f64 - 6.0)
                .collect();
            // The invariant: average weighted by π (1 for unit, d_i for degree weights).
            let pi: Vec<f64> = match weighting {
                Weighting::Unit => vec![1.0; g.agents()],
                Weighting::Degree => g.degrees(),
            };
            let mean = |x: &[f64]| {
                x.iter().zip(&pi).map(|(a, p)| a * p).sum::<f64>() / pi.iter().sum::<f64>()
            };
            let norm = |x: &[f64]| {
                let m = mean(x);
                x.iter().map(|a| (a - m).powi(2)).sum::<f64>().sqrt()
            };
            // Let the fast modes die out, then measure the log-slope.
            let (t1, t2) = (4.0 / lambda2, 8.0 / lambda2);
            let x1 = run(&w, &x0, dt, t1);
            let x2 = run(&w, &x1, dt, t2 - t1);
            let rate = (norm(&x1) / norm(&x2)).ln() / (t2 - t1);
            assert!(
                (rate - lambda2).abs() < 0.02 * lambda2,
                "rate {rate} vs λ₂ {lambda2}"
            );
            assert!((mean(&x2) - mean(&x0)).abs() < 1e-9);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn unit_weights_reach_the_plain_average(
        g in connected(),
        x0 in proptest::collection::vec(-10.0f64..10.0, 10),
    ) {
        let w = g.weighted(Weighting::Unit, 1.0).unwrap();
        let x0 = &x0[..g.agents()];
        let avg = x0.iter().sum::<f64>() / x0.len() as f64;
        let lambda2 = w.algebraic_connectivity().unwrap().unwrap();
        let x = run(&w, x0, 0.01, 25.0 / lambda2);
        for xi in x {
            prop_assert!((xi - avg).abs() < 1e-6, "{} vs {}", xi, avg);
        }
    }

    #[test]
    fn degree_weights_reach_the_degree_weighted_average(
        g in connected(),
        x0 in proptest::collection::vec(-10.0f64..10.0, 10),
        gain in 0.5f64..2.0,
    ) {
        let w = g.weighted(Weighting::Degree, gain).unwrap();
        let x0 = &x0[..g.agents()];
        let d = g.degrees();
        let target = x0.iter().zip(&d).map(|(x, d)| x * d).sum::<f64>() / d.iter().sum::<f64>();
        let lambda2 = w.algebraic_connectivity().unwrap().unwrap();
        let x = run(&w, x0, 0.01, 25.0 / lambda2);
        for xi in x {
            prop_assert!((xi - target).abs() < 1e-6, "{} vs {}", xi, target);
        }
    }
}
