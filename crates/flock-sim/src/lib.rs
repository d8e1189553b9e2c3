//! Thin simulator: scenario files, the sampled-data stepping loop and result
//! files.
//!
//! (Documentation completed below.)

mod builtin;
mod error;
#[cfg(feature = "plots")]
pub mod figures;
pub mod file;
mod output;
mod scenario;
mod sim;

pub use builtin::{
    BUILTINS, Builtin, THESIS_SCENARIOS, find as find_builtin, load as load_builtin,
};
pub use error::{Invalid, ScenarioError, SimError};
pub use file::{Location, VehicleKind};
pub use output::{
    CONSENSUS_SPREAD, RunOptions, SETTLE_TOLERANCE, Summary, SummaryBuilder, Tee, TrajectoryWriter,
    csv_header, csv_values, run_to_folder, write_summary,
};
pub use scenario::{
    Agent, DEFAULT_GRAVITY, DEFAULT_LOG_INTERVAL, DEFAULT_SPEED, Fleet, Formation, Scenario,
};
pub use sim::{AgentRow, Observer, OwnedSample, Sample, Simulation};

/// Loads a scenario from a file path, or a built-in scenario by name when no
/// such file exists and the argument has no `.toml` extension.
///
/// # Errors
/// [`ScenarioError`] naming the file, key and reason.
pub fn load(arg: &str) -> Result<Scenario, ScenarioError> {
    let path = std::path::Path::new(arg);
    if path.exists() || path.extension().is_some_and(|e| e == "toml") {
        Scenario::from_file(path)
    } else {
        load_builtin(arg)
    }
}
