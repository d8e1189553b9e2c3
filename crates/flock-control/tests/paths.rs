//! Path derivatives against central finite differences, and positions against the
//! formulas of SCENARIOS.md written with plain `sin`/`cos`, for random parameters.

mod common;

use common::{path2, path3, scale2, scale3};
use flock_control::{Path, Path2, Path3};
use nalgebra::{SVector, Vector2, Vector3};
use proptest::prelude::*;

/// Checks `p'` against `(p(γ+h) − p(γ−h))/2h` and `p''` against the central differences
/// of `p'` and of `p` (`(p(γ+h) − 2p(γ) + p(γ−h))/h²`). Steps are relative to the path's
/// scale, so the O(h²) truncation error is ~1e-8 of the derivative's size.
fn check_derivatives<const D: usize, P: Path<Point = SVector<f64, D>>>(
    path: &P,
    scale: f64,
    gamma: f64,
) -> Result<(), TestCaseError> {
    let at = |g: f64| path.sample(g);
    let s = at(gamma);
    let h = 1e-4 * scale;
    let (plus, minus) = (at(gamma + h), at(gamma - h));
    let dp_fd = (plus.p - minus.p) / (2.0 * h);
    let ddp_fd = (plus.dp - minus.dp) / (2.0 * h);
    let tol = |reference: &SVector<f64, D>| 1e-6 * (1.0 + reference.norm());
    prop_assert!(
        (dp_fd - s.dp).norm() <= tol(&s.dp),
        "p' {:?} vs finite difference {:?}",
        s.dp,
        dp_fd
    );
    prop_assert!(
        (ddp_fd - s.ddp).norm() <= tol(&s.ddp),
        "p'' {:?} vs finite difference of p' {:?}",
        s.ddp,
        ddp_fd
    );
    let h2 = 1e-3 * scale;
    let ddp_fd2 = (at(gamma + h2).p - s.p * 2.0 + at(gamma - h2).p) / (h2 * h2);
    prop_assert!(
        (ddp_fd2 - s.ddp).norm() <= 1e-5 * (1.0 + s.ddp.norm()),
        "p'' {:?} vs second difference of p {:?}",
        s.ddp,
        ddp_fd2
    );
    Ok(())
}

/// `p_d(γ)` from SCENARIOS.md's table, with plain `sin`/`cos` per term.
fn reference2(path: &Path2, gamma: f64) -> Vector2<f64> {
    match path {
        Path2::Circle(c) => {
            let s = gamma / c.scale() + c.phase();
            c.center() + c.radius() * Vector2::new(s.sin(), s.cos())
        }
        Path2::Line(l) => l.center() + gamma * l.direction(),
        Path2::Lemniscate(l) => {
            let s = gamma / l.scale() + l.phase();
            l.center() + l.a() * Vector2::new(s.sin(), s.sin() * s.cos())
        }
    }
}

fn reference3(path: &Path3, gamma: f64) -> Vector3<f64> {
    match path {
        Path3::Circle(c) => {
            let s = gamma / c.scale() + c.phase();
            c.center() + c.radius() * Vector3::new(s.sin(), s.cos(), 0.0)
        }
        Path3::Line(l) => l.center() + gamma * l.direction(),
        Path3::Lemniscate(l) => {
            let s = gamma / l.scale() + l.phase();
            l.center() + l.a() * Vector3::new(s.sin(), s.sin() * s.cos(), 0.0)
        }
        Path3::Helix(hx) => {
            let s = gamma / hx.scale() + hx.phase();
            hx.center()
                + Vector3::new(
                    hx.radius() * s.sin(),
                    hx.radius() * s.cos(),
                    -hx.climb() * s,
                )
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn planar_derivatives_match_finite_differences(path in path2(), gamma in -50.0..50.0f64) {
        check_derivatives(&path, scale2(&path), gamma)?;
    }

    #[test]
    fn spatial_derivatives_match_finite_differences(path in path3(), gamma in -50.0..50.0f64) {
        check_derivatives(&path, scale3(&path), gamma)?;
    }

    #[test]
    fn planar_positions_match_the_scenario_formulas(path in path2(), gamma in -50.0..50.0f64) {
        let p = path.sample(gamma).p;
        let r = reference2(&path, gamma);
        prop_assert!((p - r).norm() <= 1e-12 * (1.0 + r.norm()), "{p:?} vs {r:?}");
    }

    #[test]
    fn spatial_positions_match_the_scenario_formulas(path in path3(), gamma in -50.0..50.0f64) {
        let p = path.sample(gamma).p;
        let r = reference3(&path, gamma);
        prop_assert!((p - r).norm() <= 1e-12 * (1.0 + r.norm()), "{p:?} vs {r:?}");
    }
}

#[test]
fn thesis_circle_starts_at_the_top_and_moves_along_x() {
    // r 10, ρ 10 about the origin: p_d(0) = (0, 10), p_d'(0) = (1, 0), |p_d'| = r/ρ = 1.
    let path = Path2::circle(Vector2::zeros(), 10.0, 10.0, 0.0).unwrap();
    let s = path.sample(0.0);
    assert!((s.p - Vector2::new(0.0, 10.0)).norm() < 1e-15);
    assert!((s.dp - Vector2::new(1.0, 0.0)).norm() < 1e-15);
    assert!((s.ddp - Vector2::new(0.0, -0.1)).norm() < 1e-15);
    let quarter = path.sample(10.0 * std::f64::consts::FRAC_PI_2);
    assert!((quarter.p - Vector2::new(10.0, 0.0)).norm() < 1e-12);
}

#[test]
fn helix_climbs_upward_in_ned() {
    let path = Path3::helix(Vector3::new(0.0, 0.0, -5.0), 10.0, 10.0, 0.5, 0.0).unwrap();
    let s = path.sample(10.0);
    assert!(
        s.p.z < -5.0,
        "positive climb moves up (negative z): {}",
        s.p.z
    );
    assert!((s.dp.z - (-0.05)).abs() < 1e-15);
}

#[test]
fn line_direction_is_not_normalised() {
    let path = Path2::line(Vector2::new(1.0, 2.0), Vector2::new(3.0, 4.0)).unwrap();
    let s = path.sample(2.0);
    assert_eq!(s.p, Vector2::new(7.0, 10.0));
    assert_eq!(s.dp, Vector2::new(3.0, 4.0));
    assert_eq!(s.ddp, Vector2::zeros());
}
