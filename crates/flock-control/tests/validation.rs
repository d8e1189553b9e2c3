//! Every `ControlError` variant, from every constructor that can produce it, with the
//! key it names; and what validation accepts.

#![allow(clippy::unwrap_used)]

use flock_control::{
    ControlError, Path2, Path3, QuadrotorController, QuadrotorGains, Timing, UnicycleController,
    UnicycleGains,
};
use nalgebra::{Vector2, Vector3};

fn unicycle_gains() -> UnicycleGains {
    UnicycleGains {
        ke: [10.0, 10.0],
        kgamma: 10.0,
        epsilon: [-0.5, 0.0],
    }
}

fn quadrotor_gains() -> QuadrotorGains {
    QuadrotorGains {
        ke: 5.0,
        kphi: 0.1,
        kgamma: 10.0,
        kpsi: 5.0,
        delta: Vector3::new(0.0, 0.0, 0.5),
        yaw: 0.0,
    }
}

fn unicycle(gains: UnicycleGains) -> Result<UnicycleController, ControlError> {
    UnicycleController::new(gains, Timing::PathFollowing)
}

fn quadrotor(gains: QuadrotorGains) -> Result<QuadrotorController, ControlError> {
    QuadrotorController::new(gains, 0.65, 9.81, Timing::PathFollowing)
}

/// The error's key, checking that its message is lower case and names the key.
fn key_of(err: ControlError) -> &'static str {
    let message = err.to_string();
    // Lower-case wording (the value itself may print as `NaN`).
    let wording = message.replace("NaN", "nan");
    assert_eq!(
        wording,
        wording.to_lowercase(),
        "lower-case message: {message}"
    );
    let key = match err {
        ControlError::NotPositive { key, .. }
        | ControlError::Negative { key, .. }
        | ControlError::NotFinite { key, .. } => key,
        ControlError::ZeroEpsilon => "epsilon[0]",
        ControlError::ZeroDelta3 => "delta[2]",
        ControlError::ZeroDirection => "direction",
    };
    assert!(message.contains(key), "{message:?} names {key}");
    key
}

#[test]
fn thesis_parameters_are_accepted() {
    unicycle(unicycle_gains()).unwrap();
    quadrotor(quadrotor_gains()).unwrap();
    // Gravity may be zero or negative (any finite value); ε₂ and δ₁, δ₂ may be anything.
    QuadrotorController::new(quadrotor_gains(), 0.65, 0.0, Timing::PathFollowing).unwrap();
    Path2::circle(Vector2::zeros(), 10.0, 10.0, 0.0).unwrap();
    Path3::helix(Vector3::zeros(), 10.0, 10.0, -1.0, 2.0).unwrap();
}

#[test]
fn not_positive() {
    let bad = [0.0, -1.0, f64::NAN, f64::INFINITY];
    for value in bad {
        let mut g = unicycle_gains();
        g.ke[0] = value;
        assert_eq!(key_of(unicycle(g).unwrap_err()), "ke[0]");
        let mut g = unicycle_gains();
        g.ke[1] = value;
        assert_eq!(key_of(unicycle(g).unwrap_err()), "ke[1]");
        let mut g = unicycle_gains();
        g.kgamma = value;
        assert_eq!(key_of(unicycle(g).unwrap_err()), "kgamma");

        let mut g = quadrotor_gains();
        g.ke = value;
        assert_eq!(key_of(quadrotor(g).unwrap_err()), "ke");
        let mut g = quadrotor_gains();
        g.kphi = value;
        assert_eq!(key_of(quadrotor(g).unwrap_err()), "kphi");
        let mut g = quadrotor_gains();
        g.kgamma = value;
        assert_eq!(key_of(quadrotor(g).unwrap_err()), "kgamma");
        let mut g = quadrotor_gains();
        g.kpsi = value;
        assert_eq!(key_of(quadrotor(g).unwrap_err()), "kpsi");
        let err = QuadrotorController::new(quadrotor_gains(), value, 9.81, Timing::PathFollowing)
            .unwrap_err();
        assert_eq!(key_of(err), "mass");

        let c2 = Vector2::zeros();
        let c3 = Vector3::zeros();
        assert_eq!(
            key_of(Path2::circle(c2, value, 1.0, 0.0).unwrap_err()),
            "radius"
        );
        assert_eq!(
            key_of(Path2::circle(c2, 1.0, value, 0.0).unwrap_err()),
            "scale"
        );
        assert_eq!(
            key_of(Path3::circle(c3, value, 1.0, 0.0).unwrap_err()),
            "radius"
        );
        assert_eq!(
            key_of(Path2::lemniscate(c2, value, 1.0, 0.0).unwrap_err()),
            "a"
        );
        assert_eq!(
            key_of(Path3::lemniscate(c3, 1.0, value, 0.0).unwrap_err()),
            "scale"
        );
        assert_eq!(
            key_of(Path3::helix(c3, value, 1.0, 0.0, 0.0).unwrap_err()),
            "radius"
        );
        assert_eq!(
            key_of(Path3::helix(c3, 1.0, value, 0.0, 0.0).unwrap_err()),
            "scale"
        );
    }
    let message = unicycle(UnicycleGains {
        ke: [-2.5, 1.0],
        ..unicycle_gains()
    })
    .unwrap_err()
    .to_string();
    assert_eq!(message, "`ke[0]` must be positive and finite, got -2.5");
}

#[test]
fn negative_kgamma_in_tracking() {
    // Tracking does not use k_γ: 0 ("not given") is fine, a negative or NaN one is not.
    let mut g = unicycle_gains();
    g.kgamma = 0.0;
    UnicycleController::new(g, Timing::Tracking).unwrap();
    let mut q = quadrotor_gains();
    q.kgamma = 0.0;
    QuadrotorController::new(q, 0.65, 9.81, Timing::Tracking).unwrap();
    for value in [-1.0, f64::NAN, f64::INFINITY] {
        g.kgamma = value;
        let err = UnicycleController::new(g, Timing::Tracking).unwrap_err();
        assert!(matches!(err, ControlError::Negative { .. }), "{err:?}");
        assert_eq!(key_of(err), "kgamma");
        q.kgamma = value;
        let err = QuadrotorController::new(q, 0.65, 9.81, Timing::Tracking).unwrap_err();
        assert!(matches!(err, ControlError::Negative { .. }), "{err:?}");
        assert_eq!(key_of(err), "kgamma");
    }
}

#[test]
fn not_finite() {
    for value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut g = unicycle_gains();
        g.epsilon[0] = value;
        assert_eq!(key_of(unicycle(g).unwrap_err()), "epsilon[0]");
        let mut g = unicycle_gains();
        g.epsilon[1] = value;
        assert_eq!(key_of(unicycle(g).unwrap_err()), "epsilon[1]");

        for (i, key) in ["delta[0]", "delta[1]", "delta[2]"].into_iter().enumerate() {
            let mut g = quadrotor_gains();
            g.delta[i] = value;
            assert_eq!(key_of(quadrotor(g).unwrap_err()), key);
        }
        let mut g = quadrotor_gains();
        g.yaw = value;
        assert_eq!(key_of(quadrotor(g).unwrap_err()), "yaw");
        let err = QuadrotorController::new(quadrotor_gains(), 0.65, value, Timing::PathFollowing)
            .unwrap_err();
        assert_eq!(key_of(err), "gravity");

        let c2 = Vector2::zeros();
        let c3 = Vector3::zeros();
        let bad2 = Vector2::new(0.0, value);
        let bad3 = Vector3::new(0.0, 0.0, value);
        assert_eq!(
            key_of(Path2::circle(bad2, 1.0, 1.0, 0.0).unwrap_err()),
            "center[1]"
        );
        assert_eq!(
            key_of(Path3::circle(bad3, 1.0, 1.0, 0.0).unwrap_err()),
            "center[2]"
        );
        assert_eq!(
            key_of(Path2::circle(c2, 1.0, 1.0, value).unwrap_err()),
            "phase"
        );
        assert_eq!(
            key_of(Path2::lemniscate(bad2, 1.0, 1.0, 0.0).unwrap_err()),
            "center[1]"
        );
        assert_eq!(
            key_of(Path3::lemniscate(c3, 1.0, 1.0, value).unwrap_err()),
            "phase"
        );
        assert_eq!(key_of(Path2::line(bad2, c2).unwrap_err()), "center[1]");
        assert_eq!(key_of(Path2::line(c2, bad2).unwrap_err()), "direction[1]");
        assert_eq!(key_of(Path3::line(c3, bad3).unwrap_err()), "direction[2]");
        assert_eq!(
            key_of(Path3::helix(bad3, 1.0, 1.0, 0.0, 0.0).unwrap_err()),
            "center[2]"
        );
        assert_eq!(
            key_of(Path3::helix(c3, 1.0, 1.0, value, 0.0).unwrap_err()),
            "climb"
        );
        assert_eq!(
            key_of(Path3::helix(c3, 1.0, 1.0, 0.0, value).unwrap_err()),
            "phase"
        );
    }
}

#[test]
fn zero_epsilon() {
    for eps1 in [0.0, -0.0, 1e-310] {
        let mut g = unicycle_gains();
        g.epsilon[0] = eps1;
        let err = unicycle(g).unwrap_err();
        assert_eq!(err, ControlError::ZeroEpsilon, "ε₁ = {eps1:e}");
        key_of(err);
    }
    // ε₂ = 0 (the thesis) and ε₁ of either sign are fine.
    let mut g = unicycle_gains();
    g.epsilon = [0.5, 0.0];
    unicycle(g).unwrap();
}

#[test]
fn zero_delta3() {
    for delta in [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.5, 0.0, 0.0),
        Vector3::new(0.3, -0.2, -0.0),
        Vector3::new(0.3, 0.0, 1e-310),
    ] {
        let mut g = quadrotor_gains();
        g.delta = delta;
        let err = quadrotor(g).unwrap_err();
        assert_eq!(err, ControlError::ZeroDelta3, "δ = {delta:?}");
        key_of(err);
    }
    let mut g = quadrotor_gains();
    g.delta = Vector3::new(0.3, -0.2, -0.1);
    quadrotor(g).unwrap();
}

#[test]
fn zero_direction() {
    assert_eq!(
        Path2::line(Vector2::zeros(), Vector2::zeros()).unwrap_err(),
        ControlError::ZeroDirection
    );
    let err = Path3::line(Vector3::zeros(), Vector3::new(0.0, -0.0, 0.0)).unwrap_err();
    assert_eq!(err, ControlError::ZeroDirection);
    key_of(err);
}
