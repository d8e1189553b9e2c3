//! Runs every built-in scenario and prints its summary as JSON.
#![allow(clippy::print_stdout, clippy::unwrap_used)]

fn main() {
    for b in flock_sim::BUILTINS {
        let scenario = flock_sim::load_builtin(b.name).unwrap();
        let mut summary = flock_sim::SummaryBuilder::new(&scenario);
        let start = std::time::Instant::now();
        flock_sim::Simulation::new(&scenario)
            .unwrap()
            .run(&mut summary)
            .unwrap();
        summary.measured(start.elapsed().as_secs_f64());
        println!("{}", serde_json::to_string(&summary.finish()).unwrap());
    }
}
