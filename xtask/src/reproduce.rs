//! `cargo xtask reproduce`: runs the built-in thesis scenarios and writes
//! `docs/reproduction/` (results, figures and the report).

use flock_sim::figures::{FigureData, write_figures};
use flock_sim::{
    AgentRow, CONSENSUS_SPREAD, Fleet, Observer, SETTLE_TOLERANCE, Sample, Scenario, SimError,
    Summary, SummaryBuilder, Tee, TrajectoryWriter, write_summary,
};
use std::fmt::Write as _;
use std::path::Path;

/// Position error within this of its final value counts as "on the path" (MATH.md §8).
const REACH_TOLERANCE: f64 = 0.1;

/// Every logged position error, per agent (the thesis flocks are small).
#[derive(Default)]
struct ErrorHistory {
    t: Vec<f64>,
    pos_err: Vec<Vec<f64>>,
}

impl Observer for ErrorHistory {
    fn observe(&mut self, sample: &Sample<'_>) -> Result<(), SimError> {
        if self.pos_err.is_empty() {
            self.pos_err = vec![Vec::new(); sample.rows.len()];
        }
        self.t.push(sample.time);
        for (h, row) in self.pos_err.iter_mut().zip(sample.rows) {
            h.push(row.pos_err);
        }
        Ok(())
    }
}

impl ErrorHistory {
    /// Per agent: the first logged time after which the error stays within
    /// [`REACH_TOLERANCE`] of its final value.
    fn reach_times(&self) -> Vec<Option<f64>> {
        self.pos_err
            .iter()
            .map(|h| {
                let last = *h.last()?;
                let mut since = None;
                for (t, e) in self.t.iter().zip(h) {
                    if (e - last).abs() <= REACH_TOLERANCE {
                        since.get_or_insert(*t);
                    } else {
                        since = None;
                    }
                }
                since
            })
            .collect()
    }
}

/// What one scenario run gives the report.
struct Outcome {
    scenario: Scenario,
    summary: Summary,
    reach: Vec<Option<f64>>,
    final_rows: Vec<AgentRow>,
}

/// Keeps the rows of the final sample.
#[derive(Default)]
struct FinalRows(Vec<AgentRow>);

impl Observer for FinalRows {
    fn observe(&mut self, sample: &Sample<'_>) -> Result<(), SimError> {
        if sample.is_final {
            self.0 = sample.rows.to_vec();
        }
        Ok(())
    }
}

fn run_one(name: &str, out: &Path) -> Result<Outcome, String> {
    let scenario = flock_sim::load_builtin(name).map_err(|e| e.to_string())?;
    let dir = out.join(&scenario.name);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut summary = SummaryBuilder::new(&scenario);
    let mut trajectory =
        TrajectoryWriter::create(&dir.join("trajectory.csv")).map_err(|e| e.to_string())?;
    let mut figures = FigureData::new();
    let mut history = ErrorHistory::default();
    let mut last = FinalRows::default();
    let mut sim = flock_sim::Simulation::new(&scenario).map_err(|e| e.to_string())?;
    sim.run(&mut Tee(vec![
        &mut summary,
        &mut trajectory,
        &mut figures,
        &mut history,
        &mut last,
    ]))
    .map_err(|e| format!("{name}: {e}"))?;
    trajectory.flush().map_err(|e| e.to_string())?;
    // No measurements: the committed files must not change from run to run.
    let summary = summary.finish();
    write_summary(&summary, &dir.join("summary.json")).map_err(|e| e.to_string())?;
    write_figures(&scenario, &figures, &dir).map_err(|e| e.to_string())?;
    Ok(Outcome {
        reach: history.reach_times(),
        final_rows: last.0,
        scenario,
        summary,
    })
}

/// Runs every built-in scenario into `out` and writes the report there.
pub(crate) fn reproduce(out: &Path) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut outcomes = Vec::new();
    for b in flock_sim::BUILTINS {
        outcomes.push(run_one(b.name, out)?);
    }
    let report = report(&outcomes)?;
    let path = out.join("README.md");
    std::fs::write(&path, report).map_err(|e| format!("{}: {e}", path.display()))
}

fn find<'a>(outcomes: &'a [Outcome], name: &str) -> Result<&'a Outcome, String> {
    outcomes
        .iter()
        .find(|o| o.scenario.name == name)
        .ok_or_else(|| format!("scenario {name} was not run"))
}

/// The analytic final position error: `|ε|` for unicycles, `|δ|/(k_e + 1/k_Φ)`
/// for quadrotors (MATH.md §3, §4).
fn analytic_error(scenario: &Scenario) -> Option<f64> {
    match &scenario.fleet {
        Fleet::Unicycle { gains, .. } => Some(gains.epsilon[0].hypot(gains.epsilon[1])),
        Fleet::Quadrotor { gains, .. } => Some(gains.delta.norm() / (gains.ke + 1.0 / gains.kphi)),
        Fleet::Integrator(_) => None,
    }
}

fn opt(t: Option<f64>) -> String {
    t.map_or_else(|| "never".to_owned(), |t| format!("{t:.1} s"))
}

fn yes(b: bool) -> &'static str {
    if b { "**holds**" } else { "**does not hold**" }
}

fn max_abs_dev(values: &[f64], target: f64) -> f64 {
    values
        .iter()
        .map(|v| (v - target).abs())
        .fold(0.0, f64::max)
}

fn latest(times: &[Option<f64>]) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (i, t) in times.iter().enumerate() {
        let t = t.unwrap_or(f64::INFINITY);
        if best.is_none_or(|(_, b)| t > b) {
            best = Some((i, t));
        }
    }
    best
}

/// The report `docs/reproduction/README.md`.
fn report(outcomes: &[Outcome]) -> Result<String, String> {
    let mut r = String::new();
    let w = &mut r;
    let _ = writeln!(w, "# Reproduction of the thesis simulations\n");
    let _ = writeln!(
        w,
        "Generated by `cargo xtask reproduce` from the built-in scenarios (`flock list`); do not edit by hand. \
         `cargo xtask reproduce --check` regenerates everything into a temporary folder and fails if any number \
         differs from what is committed here by more than 1e-9 relative.\n"
    );
    let _ = writeln!(
        w,
        "Each folder holds the scenario's `summary.json`, its `trajectory.csv` (rows every 0.1 s) and its figures. \
         All runs use the conventions of MATH.md §6: fixed step, one control evaluation per step with the inputs \
         held, RK4 for the vehicles and the exact update of the virtual targets.\n"
    );

    // ---- Claims.
    let _ = writeln!(w, "## The thesis's claims (MATH.md §8)\n");
    let _ = writeln!(w, "| claim | scenario | measured | |\n|---|---|---|---|");
    for name in flock_sim::THESIS_SCENARIOS {
        let o = find(outcomes, name)?;
        let analytic = analytic_error(&o.scenario).unwrap_or(f64::NAN);
        let errors = o.summary.final_pos_err.clone().unwrap_or_default();
        let dev = max_abs_dev(&errors, analytic);
        let _ = writeln!(
            w,
            "| every vehicle converges to its path: final error = {analytic:.4} m | `{name}` | max \\|final error − {analytic:.4}\\| = {dev:.1e} m | {} |",
            yes(dev < 1e-3)
        );
    }
    for name in flock_sim::THESIS_SCENARIOS {
        let o = find(outcomes, name)?;
        let gd = o.summary.final_gamma_dot.clone().unwrap_or_default();
        let dev = max_abs_dev(&gd, o.scenario.speed);
        let flock = o.scenario.agents() > 1;
        let spread = o.summary.final_gamma_spread;
        let measured = if flock {
            format!("max \\|γ̇ − v_f\\| = {dev:.1e}, final γ spread = {spread:.1e}")
        } else {
            format!("\\|γ̇ − v_f\\| = {dev:.1e}")
        };
        let claim = if flock {
            "γ̇ → v_f and all γ agree"
        } else {
            "γ̇ → v_f"
        };
        let _ = writeln!(
            w,
            "| {claim} (v_f = {}) | `{name}` | {measured} | {} |",
            o.scenario.speed,
            yes(dev < 1e-3 && spread < 1e-3)
        );
    }
    for (complete, sparse) in [
        ("unicycle_cpf_complete", "unicycle_cpf_line"),
        ("quad_cpf_complete", "quad_cpf_levels"),
    ] {
        let (c, s) = (find(outcomes, complete)?, find(outcomes, sparse)?);
        let (tc, ts) = (c.summary.consensus_time, s.summary.consensus_time);
        let holds = matches!((tc, ts), (Some(a), Some(b)) if b > a);
        let _ = writeln!(
            w,
            "| the sparse graph reaches consensus (spread < {CONSENSUS_SPREAD}) later | `{sparse}` vs `{complete}` | {} vs {} | {} |",
            opt(ts),
            opt(tc),
            yes(holds)
        );
    }
    for (sparse, ends) in [
        ("unicycle_cpf_line", vec![0usize, 4]),
        ("quad_cpf_levels", vec![0usize, 3]),
    ] {
        let s = find(outcomes, sparse)?;
        let settle = s.summary.settle_time.clone().unwrap_or_default();
        let last = latest(&settle);
        let holds = last.is_some_and(|(i, t)| {
            ends.contains(&i)
                || ends
                    .iter()
                    .any(|&e| settle.get(e).copied().flatten() == Some(t))
        });
        let names: Vec<String> = ends.iter().map(|e| (e + 1).to_string()).collect();
        let _ = writeln!(
            w,
            "| its end agents ({}) settle last (\\|γ̇ − v_f\\| < {SETTLE_TOLERANCE} from then on) | `{sparse}` | last: agent {} at {} | {} |",
            names.join(" and "),
            last.map_or(0, |(i, _)| i + 1),
            last.map_or_else(|| "never".to_owned(), |(_, t)| format!("{t:.1} s")),
            yes(holds)
        );
    }
    for name in ["quad_cpf_complete", "quad_cpf_levels"] {
        let o = find(outcomes, name)?;
        let mean = |r: std::ops::Range<usize>| {
            let v: Vec<f64> = o.reach[r]
                .iter()
                .map(|t| t.unwrap_or(f64::INFINITY))
                .collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        let (lower, upper) = (mean(0..3), mean(3..6));
        let _ = writeln!(
            w,
            "| the upper level (drones 4–6, 10 m) reaches its paths (error within {REACH_TOLERANCE} m of its final value) later | `{name}` | mean {upper:.1} s vs {lower:.1} s for the lower level | {} |",
            yes(upper > lower)
        );
    }
    let _ = writeln!(w);

    // ---- Agreement examples.
    let _ = writeln!(
        w,
        "## Agreement protocol examples (thesis §2.2.4, figure 2.5)\n"
    );
    let _ = writeln!(
        w,
        "Integrators `ẋ = −L x`, unit weights, `x(0) = (1, 2, 3)`, `dt = 0.01 s`, 10 s. The complete graph (a) and the \
         directed cycle (b) are balanced, so they agree on the average 2; in (c) agents 2 and 3 follow agent 1, the root \
         of the only spanning tree, and agree on its value 1.\n"
    );
    let _ = writeln!(
        w,
        "| scenario | graph | expected | final x | final spread | consensus time |\n|---|---|---|---|---|---|"
    );
    for (name, graph, expected) in [
        ("agreement_complete", "(a) complete", 2.0),
        ("agreement_cycle", "(b) directed cycle", 2.0),
        ("agreement_leader", "(c) leader", 1.0),
    ] {
        let o = find(outcomes, name)?;
        let xs: Vec<String> = o
            .final_rows
            .iter()
            .map(|r| format!("{:.6}", r.position[0]))
            .collect();
        let _ = writeln!(
            w,
            "| `{name}` | {graph} | {expected} | {} | {:.1e} | {} |",
            xs.join(", "),
            o.summary.final_gamma_spread,
            opt(o.summary.consensus_time)
        );
    }
    let _ = writeln!(w);
    for name in ["agreement_complete", "agreement_cycle", "agreement_leader"] {
        let _ = writeln!(w, "![{name}]({name}/states.svg)");
    }
    let _ = writeln!(w);

    // ---- Per scenario.
    for name in flock_sim::THESIS_SCENARIOS {
        let o = find(outcomes, name)?;
        let s = &o.summary;
        let _ = writeln!(w, "## `{name}`\n");
        if let Some(d) = &o.scenario.description {
            let _ = writeln!(w, "{d}\n");
        }
        let _ = writeln!(
            w,
            "{} agents, {} steps of {} s, v_f = {}; λ₂(L_W) = {}; consensus time {}.\n",
            s.agents,
            s.steps,
            s.dt,
            o.scenario.speed,
            s.lambda2
                .map_or_else(|| "—".to_owned(), |l| format!("{l:.5}")),
            opt(s.consensus_time)
        );
        let analytic = analytic_error(&o.scenario).unwrap_or(f64::NAN);
        let _ = writeln!(
            w,
            "| agent | final error [m] | analytic [m] | final γ | final γ̇ | settled (γ̇) | on path (error) |\n|---|---|---|---|---|---|---|"
        );
        for i in 0..s.agents {
            let get = |v: &Option<Vec<f64>>| {
                v.as_ref()
                    .and_then(|v| v.get(i).copied())
                    .unwrap_or(f64::NAN)
            };
            let settle = s
                .settle_time
                .as_ref()
                .and_then(|v| v.get(i).copied())
                .flatten();
            let _ = writeln!(
                w,
                "| {} | {:.6} | {analytic:.6} | {:.4} | {:.6} | {} | {} |",
                i + 1,
                get(&s.final_pos_err),
                get(&s.final_gamma),
                get(&s.final_gamma_dot),
                opt(settle),
                opt(o.reach.get(i).copied().flatten())
            );
        }
        if let Some(m) = s.max_orthonormality_error {
            let _ = writeln!(w, "\nLargest ‖RᵀR − I‖ over the logged rows: {m:.1e}.");
        }
        let _ = writeln!(w);
        let figures: &[&str] = match o.scenario.fleet {
            Fleet::Quadrotor { .. } => &[
                "trajectory_top",
                "trajectory_side",
                "position_error",
                "gamma",
                "gamma_dot",
                "roll",
                "pitch",
            ],
            _ => &[
                "trajectory_top",
                "position_error",
                "gamma",
                "gamma_dot",
                "speed",
                "turn_rate",
            ],
        };
        for f in figures {
            let _ = writeln!(w, "![{name} {f}]({name}/{f}.svg)");
        }
        let _ = writeln!(w);
    }

    // ---- Deviations.
    let _ = writeln!(
        w,
        "## Where these results differ from the printed thesis (MATH.md §7)\n"
    );
    for line in DEVIATIONS {
        let _ = writeln!(w, "* {line}");
    }
    Ok(r)
}

/// MATH.md §7, in short.
const DEVIATIONS: &[&str] = &[
    "The unicycle error includes the offset: `e = Rᵀ(p − p_d) + ε` (eqs. 4.2, 4.5); only then does `Δ` of 4.6–4.7 appear and the error settle at `|ε|`, as the thesis's own figures show.",
    "The path-parameter speed is `γ̇ = v_d + z` (the sign in eq. 4.25 is a typo given 4.24).",
    "The quadrotor's `h₀` contains gravity `g Rᵀe3` and the `t₂ v_d²`, `t₁ v̇_d` terms of the full derivative of `r₁` (eqs. 4.33, 4.38); without gravity the vehicle falls.",
    "The quadrotor's `γ̈` law is `v̇_d + eᵀt₁ + Φᵀc − k_γ z` (eq. 4.42 as printed does not cancel the cross terms); both laws gain the `v̇_d` term once consensus makes `v_d` vary (eqs. 4.20, 4.42).",
    "The drones' \"ε = [0 0 0.5]\" of §5.2 is the backstepping design vector `δ`; the drone error has no offset.",
    "Paths are circles with a parameter scale `ρ` (the innermost radius in a flock): `γ̇ → v_f` is then a speed in m/s on the innermost circle, which the speed limits allow; the printed `x = r sin γ` at 0.75 rad/s would not be feasible.",
    "Heights are NED: the 5 m and 10 m levels are `z = −5` and `z = −10`; thrust is a force, `0 ≤ T ≤ 20 N` (`m g` = 6.38 N hovers).",
    "Attitude is integrated on SO(3) (`Ṙ = R sk(ω)`), never as Euler angles (figure 2.8's shortcut is only right near hover); ZYX Euler angles are only reported.",
    "Initial unicycle positions follow the printed formula `x₀ = −(n − 1)`.",
    "Degrees are in-degrees of the receiving agent (equal to the thesis's out-degrees on undirected graphs); the Coriolis term of eq. 3.4 scales with the mass.",
    "Not reproduced: \"drones from the top trajectories had their γ lower\" (§5.2.2.4). With the printed start `x₀ = 5` the upper drones start 5 m ahead along their paths and lead at first; they do reach their paths later, as the table above shows.",
];
