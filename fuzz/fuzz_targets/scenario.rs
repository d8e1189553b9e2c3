//! Arbitrary bytes as a scenario file: parsing, validation, error messages
//! and, for accepted scenarios, a bounded run (at most `MAX_STEPS` steps)
//! with the summary and CSV observers. Nothing may panic.

#![no_main]

use flock_sim::Observer as _;
use flock_sim::{Sample, Scenario, Simulation, SummaryBuilder, TrajectoryWriter};
use libfuzzer_sys::fuzz_target;

/// Steps run per accepted scenario (a fuzz input may ask for 10^15).
const MAX_STEPS: usize = 200;

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    let scenario = match Scenario::from_toml(src, "fuzz.toml") {
        Ok(s) => s,
        Err(e) => {
            // The error path re-parses with spans to find the key and location.
            let message = e.to_string();
            assert!(!message.is_empty());
            let _ = (e.key(), e.location(), e.reason());
            return;
        }
    };
    run_bounded(&scenario);
});

fn run_bounded(scenario: &Scenario) {
    let _ = scenario.check();
    let mut sim = match Simulation::new(scenario) {
        Ok(sim) => sim,
        Err(e) => {
            let _ = e.to_string();
            return;
        }
    };
    let mut summary = SummaryBuilder::new(scenario);
    let mut csv = TrajectoryWriter::new(std::io::sink(), "trajectory.csv");
    let mut failure = None;
    for _ in 0..MAX_STEPS {
        if sim.is_done() {
            break;
        }
        if let Err(e) = sim.step() {
            failure = Some(e.to_string());
            break;
        }
    }
    let (step, time, vehicle, done) =
        (sim.current_step(), sim.time(), sim.vehicle(), sim.is_done());
    let rows = sim.current_rows();
    let sample = Sample {
        step,
        time,
        is_final: done,
        vehicle,
        rows,
    };
    let _ = summary.observe(&sample);
    let _ = csv.observe(&sample);
    let _ = csv.into_inner();
    if let Some(reason) = failure {
        summary.fail(&reason);
    }
    summary.measured(0.0);
    let _ = serde_json::to_string_pretty(&summary.finish());
}
