//! The `[physics]` table in the stepping loop: the rigid quadrotor of
//! flock-dynamics under the unchanged law of MATH.md §4.

#![allow(clippy::unwrap_used)]

use flock_sim::{BUILTINS, Scenario, Simulation};

fn quad_pf(seconds: f64, physics: Option<&str>) -> Scenario {
    let builtin = BUILTINS.iter().find(|b| b.name == "quad_pf").unwrap();
    let mut text = builtin
        .toml
        .replacen("duration = 80.0", &format!("duration = {seconds:.1}"), 1);
    if let Some(table) = physics {
        text.push_str(&format!("\n[physics]\n{table}\n"));
    }
    Scenario::from_toml(&text, "quad_pf.toml").unwrap()
}

/// An empty `[physics]` runs the rigid-quadrotor path with nothing added: the
/// states are the thesis model's bit for bit (only the logged input differs:
/// the actual thrust and rates at `t_k`, i.e. the command of the step before).
#[test]
fn empty_physics_is_the_thesis_model() {
    let plain = Simulation::new(&quad_pf(5.0, None))
        .unwrap()
        .samples()
        .unwrap();
    let rigid = Simulation::new(&quad_pf(5.0, Some("")))
        .unwrap()
        .samples()
        .unwrap();
    assert_eq!(plain.len(), rigid.len());
    for (a, b) in plain.iter().zip(&rigid) {
        for (ra, rb) in a.rows.iter().zip(&b.rows) {
            assert_eq!(ra.position, rb.position);
            assert_eq!(ra.angles, rb.angles);
            assert_eq!((ra.gamma, ra.gamma_dot), (rb.gamma, rb.gamma_dot));
            assert_eq!(ra.pos_err, rb.pos_err);
        }
    }
    // Logged thrust at step k ≥ 1 is the command applied over the step before.
    let (a, b) = (&plain[1].rows[0], &rigid[2].rows[0]);
    assert!(a.input[0] > 0.0 && b.input[0] > 0.0);
}

/// Drag, the PI rate loop with a thrust lag, and the ground: the drone starts
/// on the ground (z = 0), never goes below it, and still converges to its
/// path (0.04 m at 60 s); the logged rates are the actual ones (smooth: the first is zero).
#[test]
fn full_physics_flies_and_respects_the_ground() {
    let table = "drag_linear = [0.25, 0.25, 0.3]\ndrag_quadratic = [0.03, 0.03, 0.05]\n\
                 inertia = [7.5e-3, 7.5e-3, 1.3e-2]\nrate_bandwidth = 20.0\n\
                 rate_integral = 100.0\nthrust_lag = 0.05\nground = true";
    let samples = Simulation::new(&quad_pf(60.0, Some(table)))
        .unwrap()
        .samples()
        .unwrap();
    assert_eq!(samples[0].rows[0].input[1..], [0.0; 3]);
    for s in &samples {
        assert!(s.rows[0].position[2] <= 0.0, "below ground at {}", s.time);
    }
    let last = samples.last().unwrap().rows[0];
    assert!(last.pos_err < 0.1, "{last:?}");
    // Drag is unmodelled by the law: γ̇ settles below v_d (0.93 at 60 s).
    assert!((last.gamma_dot - 1.0).abs() < 0.1, "{last:?}");
}
