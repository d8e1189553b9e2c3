//! The thesis simulations (MATH.md §8) and what the thesis claims of them.
#![allow(clippy::unwrap_used)]

use flock_sim::{
    Observer, Sample, SimError, Simulation, Summary, SummaryBuilder, Tee, load_builtin,
};

/// Runs a built-in scenario; returns its summary and every logged position error.
fn run(name: &str) -> (Summary, Vec<f64>, Vec<Vec<f64>>) {
    let scenario = load_builtin(name).unwrap();
    let mut summary = SummaryBuilder::new(&scenario);
    let mut t = Vec::new();
    let mut errors: Vec<Vec<f64>> = vec![Vec::new(); scenario.agents()];
    let mut history = |s: &Sample<'_>| -> Result<(), SimError> {
        t.push(s.time);
        for (e, r) in errors.iter_mut().zip(s.rows) {
            e.push(r.pos_err);
        }
        Ok(())
    };
    Simulation::new(&scenario)
        .unwrap()
        .run(&mut Tee(vec![&mut summary, &mut history]))
        .unwrap();
    (summary.finish(), t, errors)
}

fn assert_close_all(values: &[f64], target: f64, tol: f64, what: &str) {
    for (i, v) in values.iter().enumerate() {
        assert!(
            (v - target).abs() < tol,
            "{what} of agent {}: {v} vs {target}",
            i + 1
        );
    }
}

/// First logged time after which the error stays within 0.1 m of its final value.
fn reach_time(t: &[f64], e: &[f64]) -> f64 {
    let last = *e.last().unwrap();
    let mut since = f64::INFINITY;
    for (t, e) in t.iter().zip(e) {
        if (e - last).abs() <= 0.1 {
            since = since.min(*t);
        } else {
            since = f64::INFINITY;
        }
    }
    since
}

#[test]
fn unicycles_settle_at_epsilon_and_agree() {
    let (pf, _, _) = run("unicycle_pf");
    assert_close_all(&pf.final_pos_err.unwrap(), 0.5, 1e-3, "final error");
    assert_close_all(&pf.final_gamma_dot.unwrap(), 1.0, 1e-3, "final γ̇");

    let (complete, _, _) = run("unicycle_cpf_complete");
    let (line, _, _) = run("unicycle_cpf_line");
    for s in [&complete, &line] {
        assert_close_all(s.final_pos_err.as_ref().unwrap(), 0.5, 1e-3, "final error");
        assert_close_all(s.final_gamma_dot.as_ref().unwrap(), 0.75, 1e-3, "final γ̇");
        assert!(
            s.final_gamma_spread < 1e-3,
            "spread {}",
            s.final_gamma_spread
        );
    }
    // The sparse graph agrees later, and its end agents settle last.
    assert!(line.consensus_time.unwrap() > complete.consensus_time.unwrap());
    let settle: Vec<f64> = line
        .settle_time
        .unwrap()
        .iter()
        .map(|t| t.unwrap())
        .collect();
    let last = settle.iter().copied().fold(0.0, f64::max);
    assert!(
        settle[0] == last || settle[4] == last,
        "settle times {settle:?}"
    );
    assert!(settle[2] < settle[0] && settle[2] < settle[4]);
    // λ₂ of the degree-weighted Laplacian: 5/4 for K5, 1 − cos(π/4) for P5.
    assert!((complete.lambda2.unwrap() - 1.25).abs() < 1e-12);
    assert!((line.lambda2.unwrap() - (1.0 - std::f64::consts::FRAC_PI_4.cos())).abs() < 1e-12);
}

#[test]
fn quadrotors_settle_in_the_ball_and_agree() {
    let ball = 0.5 / (5.0 + 1.0 / 0.1);
    let (pf, _, _) = run("quad_pf");
    assert_close_all(&pf.final_pos_err.unwrap(), ball, 1e-3, "final error");
    assert_close_all(&pf.final_gamma_dot.unwrap(), 1.0, 1e-3, "final γ̇");
    assert!(pf.max_orthonormality_error.unwrap() < 1e-9);

    let (complete, tc, ec) = run("quad_cpf_complete");
    let (levels, tl, el) = run("quad_cpf_levels");
    for s in [&complete, &levels] {
        assert_close_all(s.final_pos_err.as_ref().unwrap(), ball, 1e-3, "final error");
        assert_close_all(s.final_gamma_dot.as_ref().unwrap(), 0.75, 1e-3, "final γ̇");
        assert!(s.final_gamma_spread < 1e-3);
        assert!(s.max_orthonormality_error.unwrap() < 1e-9);
    }
    assert!(levels.consensus_time.unwrap() > complete.consensus_time.unwrap());
    // The ends of the levels path 1–2–3–6–5–4 (agents 1 and 4) settle last.
    let settle: Vec<f64> = levels
        .settle_time
        .unwrap()
        .iter()
        .map(|t| t.unwrap())
        .collect();
    let last = settle.iter().copied().fold(0.0, f64::max);
    assert!(
        settle[0] == last || settle[3] == last,
        "settle times {settle:?}"
    );
    // The upper level (agents 4–6) reaches its paths later than the lower one.
    for (t, e) in [(&tc, &ec), (&tl, &el)] {
        let reach: Vec<f64> = e.iter().map(|e| reach_time(t, e)).collect();
        let lower = reach[..3].iter().sum::<f64>() / 3.0;
        let upper = reach[3..].iter().sum::<f64>() / 3.0;
        assert!(upper > lower, "reach times {reach:?}");
    }
}

#[test]
fn agreement_examples_reach_their_values() {
    for (name, value) in [
        ("agreement_complete", 2.0),
        ("agreement_cycle", 2.0),
        ("agreement_leader", 1.0),
    ] {
        let scenario = load_builtin(name).unwrap();
        let samples = Simulation::new(&scenario).unwrap().samples().unwrap();
        let last = samples.last().unwrap();
        assert_eq!(last.step, 1000);
        for r in &last.rows {
            assert!(
                (r.position[0] - value).abs() < 1e-3,
                "{name}: {}",
                r.position[0]
            );
        }
        // Rows every 0.1 s plus the final one: 101 samples.
        assert_eq!(samples.len(), 101);
    }
}

/// Collects every logged row exactly, for bit-identity checks.
#[derive(Default)]
struct Everything(Vec<u64>);

impl Observer for Everything {
    fn observe(&mut self, sample: &Sample<'_>) -> Result<(), SimError> {
        self.0.push(sample.time.to_bits());
        for r in sample.rows {
            for v in r.position.iter().chain(&r.angles).chain(&r.input).chain(&[
                r.gamma,
                r.gamma_dot,
                r.v_d,
                r.lyapunov,
            ]) {
                self.0.push(v.to_bits());
            }
        }
        Ok(())
    }
}

#[test]
fn runs_are_deterministic_whatever_the_threads() {
    let scenario = load_builtin("unicycle_cpf_line").unwrap();
    let mut a = Everything::default();
    let mut b = Everything::default();
    let mut c = Everything::default();
    Simulation::new(&scenario).unwrap().run(&mut a).unwrap();
    Simulation::new(&scenario).unwrap().run(&mut b).unwrap();
    Simulation::new(&scenario)
        .unwrap()
        .with_threads(2)
        .unwrap()
        .run(&mut c)
        .unwrap();
    assert_eq!(a.0, b.0);
    assert_eq!(a.0, c.0);
}
