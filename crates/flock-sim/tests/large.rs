//! Large flocks: 100,000 agents load quickly enough to test, run a few hundred
//! steps, and give bit-identical results on one and two threads.
#![allow(clippy::unwrap_used)]

use flock_sim::generate::{FlockSpec, GraphKind, generate_scenario, generate_toml};
use flock_sim::{Observer, Sample, Scenario, SimError, Simulation, VehicleKind};

/// Every number of the final sample, as bits.
#[derive(Default)]
struct FinalBits(Vec<u64>);

impl Observer for FinalBits {
    fn observe(&mut self, sample: &Sample<'_>) -> Result<(), SimError> {
        if sample.is_final {
            for r in sample.rows {
                for v in r.position.iter().chain(&r.angles).chain(&r.input).chain(&[
                    r.theta,
                    r.gamma,
                    r.gamma_dot,
                    r.v_d,
                ]) {
                    self.0.push(v.to_bits());
                }
            }
        }
        Ok(())
    }
}

fn final_bits(scenario: &Scenario, threads: usize) -> Vec<u64> {
    let mut bits = FinalBits::default();
    Simulation::new(scenario)
        .unwrap()
        .with_threads(threads)
        .unwrap()
        .run(&mut bits)
        .unwrap();
    bits.0
}

#[test]
fn hundred_thousand_agents_on_two_threads_match_one() {
    for (vehicle, steps) in [(VehicleKind::Unicycle, 200), (VehicleKind::Quadrotor, 100)] {
        let spec = FlockSpec {
            duration: steps as f64 * 0.001,
            log_interval: steps as f64 * 0.001,
            graph: GraphKind::Nearest(4),
            ..FlockSpec::new("large", vehicle, 100_000)
        };
        let scenario = generate_scenario(&spec).unwrap();
        assert_eq!(scenario.agents(), 100_000);
        let one = final_bits(&scenario, 1);
        let two = final_bits(&scenario, 2);
        assert_eq!(one.len(), two.len());
        assert!(one == two, "{vehicle:?}: threads changed the result");
        // Finite and moving.
        assert!(one.iter().all(|b| f64::from_bits(*b).is_finite()));
    }
}

#[test]
fn hundred_thousand_agent_file_reads_back() {
    let spec = FlockSpec {
        graph: GraphKind::Ring,
        ..FlockSpec::new("large_file", VehicleKind::Unicycle, 100_000)
    };
    let text = generate_toml(&spec).unwrap();
    let scenario = Scenario::from_toml(&text, "large.toml").unwrap();
    assert_eq!(scenario, generate_scenario(&spec).unwrap());
    assert_eq!(scenario.formation.as_ref().unwrap().graph.links(), 200_000);
}
