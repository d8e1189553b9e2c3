//! Known results of the message network (SCENARIOS.md "Networks"): exact
//! reduction to the perfect exchange, delay-independent agreement with delayed
//! neighbours, the delay margin `τ* = π / (2 λ_max)` of the uniform delay,
//! agreement under loss and under switching.
#![allow(clippy::unwrap_used)]

use flock_consensus::{
    DelayMode, MessageNetwork, NetworkConfig, Receive, agreement_step, speed_assignment,
};
use flock_graph::{Graph, Weighting};
use proptest::prelude::*;
use std::f64::consts::PI;

/// The thesis's six-drone levels graph 1–2–3–6–5–4.
fn levels() -> Graph {
    Graph::from_edges(6, &[(0, 1), (1, 2), (2, 5), (4, 5), (3, 4)]).unwrap()
}

/// `x ← x + dt u` with `u` from the network; returns the spread after each second.
fn agree(net: &mut MessageNetwork, x0: &[f64], dt: f64, seconds: f64) -> (Vec<f64>, Vec<f64>) {
    let mut x = x0.to_vec();
    let mut u = vec![0.0; x.len()];
    let steps = (seconds / dt).round() as usize;
    let per_second = (1.0 / dt).round() as usize;
    let mut spreads = Vec::new();
    for k in 0..steps {
        net.exchange(k, &x, &u, None).unwrap();
        u.copy_from_slice(net.disagreement().0);
        for (xi, ui) in x.iter_mut().zip(&u) {
            *xi += dt * ui;
        }
        if (k + 1) % per_second == 0 {
            spreads.push(spread(&x));
        }
    }
    (x, spreads)
}

fn spread(x: &[f64]) -> f64 {
    max(x) - min(x)
}

const X0: [f64; 6] = [1.0, -2.0, 3.0, 0.5, 4.0, -1.0];

#[test]
fn delayed_neighbours_agree_for_short_and_long_delays() {
    // Moreau 2004 / Münz et al. 2010: ẋ_i = Σ w_ij (x_j(t − τ) − x_i(t))
    // agrees for every constant τ on a connected undirected graph. With degree
    // weights and dt ≤ 1 each new x_i is a convex combination of values of
    // the last D + 1 steps, so the hull of those steps never grows.
    let dt: f64 = 0.01;
    for (tau, seconds) in [(0.05, 100.0), (0.5, 150.0), (5.0, 1000.0)] {
        let d = (tau / dt).round() as usize;
        let config = NetworkConfig {
            delay_steps: d,
            ..NetworkConfig::default()
        };
        let mut net = MessageNetwork::new(&levels(), Weighting::Degree, 1.0, dt, &config).unwrap();
        let mut x = X0.to_vec();
        let mut u = vec![0.0; 6];
        let (mut highs, mut lows) = (vec![max(&x)], vec![min(&x)]);
        let mut hull = Vec::new();
        let steps = (seconds / dt).round() as usize;
        for k in 0..steps {
            net.exchange(k, &x, &u, None).unwrap();
            u.copy_from_slice(net.disagreement().0);
            for (xi, ui) in x.iter_mut().zip(&u) {
                *xi += dt * ui;
            }
            highs.push(max(&x));
            lows.push(min(&x));
            let from = highs.len().saturating_sub(d + 1);
            hull.push(max(&highs[from..]) - min(&lows[from..]));
        }
        let last = spread(&x);
        assert!(last < 1e-6, "τ = {tau}: final spread {last:e}, x = {x:?}");
        assert!(
            hull.windows(2).all(|w| w[1] <= w[0] + 1e-12),
            "τ = {tau}: the hull grew"
        );
    }
}

fn max(x: &[f64]) -> f64 {
    x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

fn min(x: &[f64]) -> f64 {
    x.iter().copied().fold(f64::INFINITY, f64::min)
}

#[test]
fn uniform_delay_margin() {
    // Olfati-Saber & Murray 2004: ẋ = −L_W x(t − τ) converges iff
    // τ < π / (2 λ_max(L_W)) on an undirected graph.
    let dt = 0.001;
    let cases = [
        (levels(), Weighting::Degree, 1.0),
        (Graph::complete(3).unwrap(), Weighting::Unit, 1.0),
        (Graph::ring(5).unwrap(), Weighting::Unit, 2.0),
    ];
    for (graph, weighting, gain) in cases {
        let lambda_max = graph
            .weighted(weighting, gain)
            .unwrap()
            .largest_laplacian_eigenvalue()
            .unwrap()
            .unwrap();
        let tau_star = PI / (2.0 * lambda_max);
        let n = graph.agents();
        let run = |factor: f64| {
            let config = NetworkConfig {
                delay_steps: (factor * tau_star / dt).round() as usize,
                delay_mode: DelayMode::Uniform,
                ..NetworkConfig::default()
            };
            let mut net = MessageNetwork::new(&graph, weighting, gain, dt, &config).unwrap();
            agree(&mut net, &X0[..n], dt, 100.0).1
        };
        let initial = spread(&X0[..n]);
        let stable = run(0.8);
        let unstable = run(1.2);
        let (s, u) = (*stable.last().unwrap(), *unstable.last().unwrap());
        assert!(
            s < 1e-3 * initial,
            "λ_max = {lambda_max}, τ* = {tau_star}: 0.8 τ* ends at spread {s:e}"
        );
        assert!(
            u > 1e3 * initial,
            "λ_max = {lambda_max}, τ* = {tau_star}: 1.2 τ* ends at spread {u:e}"
        );
    }
}

#[test]
fn extrapolation_does_not_change_the_agreement_without_delay() {
    // No delay: every message is fresh, t_k − t_sent = 0, nothing to predict.
    let w = levels().weighted(Weighting::Degree, 1.0).unwrap();
    let config = NetworkConfig {
        receive: Receive::Extrapolate,
        ..NetworkConfig::default()
    };
    let mut net = MessageNetwork::new(&levels(), Weighting::Degree, 1.0, 0.01, &config).unwrap();
    let (x, _) = agree(&mut net, &X0, 0.01, 5.0);
    let mut y = X0.to_vec();
    let mut scratch = vec![0.0; 6];
    for _ in 0..500 {
        agreement_step(&w, &mut y, 0.01, &mut scratch).unwrap();
    }
    assert_eq!(x, y);
}

/// A random connected undirected graph: a random spanning tree plus extra edges.
fn connected() -> impl Strategy<Value = Graph> {
    (2usize..9).prop_flat_map(|n| {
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

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The perfect network is the perfect exchange, bit for bit, for either
    /// weighting and either receive rule.
    #[test]
    fn perfect_network_reduces_exactly(
        graph in connected(),
        gain in 0.1f64..5.0,
        unit in any::<bool>(),
        extrapolate in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let n = graph.agents();
        let weighting = if unit { Weighting::Unit } else { Weighting::Degree };
        let w = graph.weighted(weighting, gain).unwrap();
        let config = NetworkConfig {
            receive: if extrapolate { Receive::Extrapolate } else { Receive::Hold },
            seed,
            ..NetworkConfig::default()
        };
        let mut net = MessageNetwork::new(&graph, weighting, gain, 0.01, &config).unwrap();
        let mut rng = flock_consensus::SplitMix64::new(seed);
        for k in 0..20 {
            let gamma: Vec<f64> = (0..n).map(|_| 10.0 * rng.next_f64() - 5.0).collect();
            let gamma_dot: Vec<f64> = (0..n).map(|_| rng.next_f64()).collect();
            net.exchange(k, &gamma, &gamma_dot, None).unwrap();
            let (mut a, mut ad) = (vec![0.0; n], vec![0.0; n]);
            let (mut b, mut bd) = (vec![0.0; n], vec![0.0; n]);
            net.assign(0.75, &mut a, &mut ad).unwrap();
            speed_assignment(&w, 0.75, &gamma, &gamma_dot, &mut b, &mut bd).unwrap();
            for i in 0..n {
                prop_assert_eq!(a[i].to_bits(), b[i].to_bits());
                prop_assert_eq!(ad[i].to_bits(), bd[i].to_bits());
            }
        }
        prop_assert_eq!(net.messages_sent(), 20 * n as u64);
        prop_assert_eq!(net.messages_delivered(), 20 * graph.links() as u64);
    }

    /// Independent loss with p < 1 still reaches agreement on a connected
    /// undirected graph; the same seed gives the same run.
    #[test]
    fn lossy_links_still_agree(graph in connected(), loss in 0.0f64..0.8, seed in any::<u64>()) {
        let n = graph.agents();
        let config = NetworkConfig { loss, seed, ..NetworkConfig::default() };
        let x0: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut a = MessageNetwork::new(&graph, Weighting::Degree, 1.0, 0.05, &config).unwrap();
        let mut b = MessageNetwork::new(&graph, Weighting::Degree, 1.0, 0.05, &config).unwrap();
        let (xa, _) = agree(&mut a, &x0, 0.05, 600.0);
        let (xb, _) = agree(&mut b, &x0, 0.05, 600.0);
        prop_assert_eq!(&xa, &xb);
        prop_assert!(spread(&xa) < 1e-6 * spread(&x0), "{:?}", xa);
    }
}
