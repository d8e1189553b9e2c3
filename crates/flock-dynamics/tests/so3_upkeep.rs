//! Scratch measurement behind the SO(3) upkeep choice documented in the
//! crate docs: drift of `‖RᵀR − I‖`, agreement with the reference
//! formulation, and cost of each option.
//!
//! Run with `cargo test -p flock-dynamics --release --test so3_upkeep -- --ignored --nocapture`.

use std::hint::black_box;
use std::time::Instant;

use flock_dynamics::{
    Model, Quadrotor, QuadrotorInput, QuadrotorState, Unicycle, UnicycleInput, UnicycleState,
    orthonormality_error, reorthonormalize, rk4_step, rk4_step_reference, rotation_from_euler_zyx,
    skew, so3_exp,
};
use nalgebra::{Matrix3, Vector3};

/// The quadrotor with the textbook RK4 and no SO(3) upkeep at all.
struct NoUpkeep(Quadrotor);

impl Model for NoUpkeep {
    type State = QuadrotorState;
    type Input = QuadrotorInput;
    fn derivative(&self, s: &QuadrotorState, u: &QuadrotorInput) -> QuadrotorState {
        self.0.derivative(s, u)
    }
    fn add_scaled(&self, s: &QuadrotorState, h: f64, r: &QuadrotorState) -> QuadrotorState {
        self.0.add_scaled(s, h, r)
    }
}

/// The quadrotor with the textbook RK4 followed by Gram–Schmidt on the columns.
struct GramSchmidt(Quadrotor);

fn gram_schmidt(r: &Matrix3<f64>) -> Matrix3<f64> {
    let c0 = r.column(0).normalize();
    let c1 = (r.column(1) - c0 * c0.dot(&r.column(1))).normalize();
    let c2 = c0.cross(&c1);
    Matrix3::from_columns(&[c0, c1, c2])
}

fn polar(r: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = r.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => u * v_t,
        _ => *r,
    }
}

impl Model for GramSchmidt {
    type State = QuadrotorState;
    type Input = QuadrotorInput;
    fn derivative(&self, s: &QuadrotorState, u: &QuadrotorInput) -> QuadrotorState {
        self.0.derivative(s, u)
    }
    fn add_scaled(&self, s: &QuadrotorState, h: f64, r: &QuadrotorState) -> QuadrotorState {
        self.0.add_scaled(s, h, r)
    }
    fn finish_step(&self, s: &mut QuadrotorState) {
        s.attitude = gram_schmidt(&s.attitude);
    }
}

/// Lie-group attitude update: RK4 for p and v as usual, then `R⁺ = R exp(dt sk(ω))`.
fn lie_step(q: &Quadrotor, s: &QuadrotorState, u: &QuadrotorInput, dt: f64) -> QuadrotorState {
    let mut next = rk4_step(q, s, u, dt);
    next.attitude = s.attitude * so3_exp(&(u.omega * dt));
    next
}

fn start() -> QuadrotorState {
    QuadrotorState {
        position: Vector3::new(1.0, -2.0, -5.0),
        attitude: rotation_from_euler_zyx(0.3, -0.2, 1.1),
        velocity: Vector3::new(0.8, -0.3, 0.2),
    }
}

fn drift(mut step: impl FnMut(&QuadrotorState) -> QuadrotorState, steps: usize) -> f64 {
    let mut x = start();
    let mut worst: f64 = 0.0;
    for k in 0..steps {
        x = step(&x);
        if k % 1000 == 999 {
            worst = worst.max(orthonormality_error(&x.attitude));
        }
    }
    worst
}

/// Nanoseconds per call of `f`, chained through its output (latency-bound, as in a simulation).
/// The best of 7 runs, since the machine is shared.
fn time_chained<T: Copy>(x0: T, iters: usize, mut f: impl FnMut(T) -> T) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..7 {
        let mut x = x0;
        let t = Instant::now();
        for _ in 0..iters {
            x = black_box(f(black_box(x)));
        }
        best = best.min(t.elapsed().as_secs_f64() * 1e9 / iters as f64);
    }
    best
}

#[test]
#[ignore = "measurement: run in release with --ignored --nocapture"]
fn measure_so3_upkeep() {
    let q = Quadrotor::new(0.65, 9.81).unwrap();
    let dt = 1e-3;
    let steps = 1_000_000;
    for (name, omega) in [
        (
            "thesis rates (1.2, -0.8, 1.57) rad/s",
            Vector3::new(1.2, -0.8, 1.57),
        ),
        (
            "high rates (10, -7, 12) rad/s",
            Vector3::new(10.0, -7.0, 12.0),
        ),
    ] {
        let u = QuadrotorInput { thrust: 7.0, omega };
        println!("== {name}, dt = {dt}, {steps} steps: max ‖RᵀR − I‖_F");
        println!(
            "  none (textbook RK4)      {:.2e}",
            drift(|x| rk4_step_reference(&NoUpkeep(q), x, &u, dt), steps)
        );
        println!(
            "  Newton–Schulz (chosen)   {:.2e}",
            drift(|x| rk4_step(&q, x, &u, dt), steps)
        );
        println!(
            "  Gram–Schmidt             {:.2e}",
            drift(|x| rk4_step_reference(&GramSchmidt(q), x, &u, dt), steps)
        );
        println!(
            "  Lie R exp(dt sk(ω))      {:.2e}",
            drift(|x| lie_step(&q, x, &u, dt), steps)
        );

        // Agreement with the reference (textbook RK4 + SVD polar factor) over one step,
        // worst over the states of a 10⁵-step trajectory.
        let mut x = start();
        let (mut fast_dev, mut lie_dev, mut gs_dev, mut ref_dev): (f64, f64, f64, f64) =
            (0.0, 0.0, 0.0, 0.0);
        for _ in 0..100_000 {
            let mut reference = rk4_step_reference(&NoUpkeep(q), &x, &u, dt);
            reference.attitude = polar(&reference.attitude);
            // Largest entry-wise deviation, relative to max(1, |entry|): positions
            // reach ~1e4 m along this trajectory, where one ulp is ~2e-12.
            let rel = |a: &[f64], b: &[f64]| {
                a.iter()
                    .zip(b)
                    .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
                    .fold(0.0, f64::max)
            };
            let dev = |s: &QuadrotorState| {
                rel(s.position.as_slice(), reference.position.as_slice())
                    .max(rel(s.attitude.as_slice(), reference.attitude.as_slice()))
                    .max(rel(s.velocity.as_slice(), reference.velocity.as_slice()))
            };
            fast_dev = fast_dev.max(dev(&rk4_step(&q, &x, &u, dt)));
            ref_dev = ref_dev.max(dev(&rk4_step_reference(&q, &x, &u, dt)));
            gs_dev = gs_dev.max(dev(&rk4_step_reference(&GramSchmidt(q), &x, &u, dt)));
            lie_dev = lie_dev.max(dev(&lie_step(&q, &x, &u, dt)));
            x = rk4_step(&q, &x, &u, dt);
        }
        println!("  one-step deviation from textbook RK4 + polar factor (max relative entry):");
        println!("    closed-form RK4 + Newton–Schulz (chosen) {fast_dev:.2e}");
        println!("    textbook RK4 + Newton–Schulz            {ref_dev:.2e}");
        println!("    textbook RK4 + Gram–Schmidt              {gs_dev:.2e}");
        println!("    Lie update                               {lie_dev:.2e}");
    }

    let iters = 3_000_000;
    let u = QuadrotorInput {
        thrust: 6.5,
        omega: Vector3::new(0.3, -0.2, 0.5),
    };
    let r0 = start().attitude;
    let bent = r0 * (Matrix3::identity() + skew(&Vector3::new(1e-3, 0.0, 0.0)) * 1e-12);
    println!("== cost (ns per call, chained)");
    println!(
        "  quadrotor rk4_step (closed form + Newton–Schulz) {:.1}",
        time_chained(start(), iters, |x| rk4_step(&q, &x, &u, dt))
    );
    println!(
        "  quadrotor rk4_step_reference (textbook + N–S)    {:.1}",
        time_chained(start(), iters, |x| rk4_step_reference(&q, &x, &u, dt))
    );
    println!(
        "  quadrotor textbook, no upkeep                    {:.1}",
        time_chained(start(), iters, |x| rk4_step_reference(
            &NoUpkeep(q),
            &x,
            &u,
            dt
        ))
    );
    println!(
        "  quadrotor Lie update                             {:.1}",
        time_chained(start(), iters, |x| lie_step(&q, &x, &u, dt))
    );
    println!(
        "  reorthonormalize (Newton–Schulz) alone           {:.1}",
        time_chained(bent, iters, |r| reorthonormalize(&r))
    );
    println!(
        "  Gram–Schmidt alone                               {:.1}",
        time_chained(bent, iters, |r| gram_schmidt(&r))
    );
    println!(
        "  SVD polar factor alone                           {:.1}",
        time_chained(bent, iters / 20, |r| polar(&r))
    );
    println!(
        "  R · so3_exp(dt ω) alone                          {:.1}",
        time_chained(r0, iters, |r| r * so3_exp(&(black_box(u.omega) * dt)))
    );
    let us = UnicycleState {
        x: 0.0,
        y: 0.0,
        theta: 0.3,
    };
    let uu = UnicycleInput { v: 1.0, omega: 0.7 };
    println!(
        "  unicycle rk4_step (angle addition)               {:.1}",
        time_chained(us, iters, |x| rk4_step(&Unicycle, &x, &uu, dt))
    );
    println!(
        "  unicycle rk4_step_reference (4 sin_cos)          {:.1}",
        time_chained(us, iters, |x| rk4_step_reference(&Unicycle, &x, &uu, dt))
    );
}
