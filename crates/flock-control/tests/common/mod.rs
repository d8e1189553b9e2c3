//! Strategies shared by the integration tests: random paths of every kind, in both
//! dimensions, with moderate parameters.

#![allow(dead_code, unreachable_pub, clippy::unwrap_used)]

use flock_control::{Path2, Path3};
use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;

pub fn center2() -> impl Strategy<Value = Vector2<f64>> {
    (-5.0..5.0f64, -5.0..5.0f64).prop_map(|(x, y)| Vector2::new(x, y))
}

pub fn center3() -> impl Strategy<Value = Vector3<f64>> {
    (-5.0..5.0f64, -5.0..5.0f64, -10.0..0.0f64).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

/// A non-zero line direction with moderate components.
pub fn direction2() -> impl Strategy<Value = Vector2<f64>> {
    (-2.0..2.0f64, -2.0..2.0f64)
        .prop_map(|(x, y)| Vector2::new(x, y))
        .prop_filter("non-zero direction", |d| d.norm() > 0.1)
}

pub fn direction3() -> impl Strategy<Value = Vector3<f64>> {
    (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64)
        .prop_map(|(x, y, z)| Vector3::new(x, y, z))
        .prop_filter("non-zero direction", |d| d.norm() > 0.1)
}

const RADIUS: std::ops::Range<f64> = 0.5..20.0;
const SCALE: std::ops::Range<f64> = 0.5..20.0;
const PHASE: std::ops::Range<f64> = -4.0..4.0;

/// Every planar kind, random parameters.
pub fn path2() -> impl Strategy<Value = Path2> {
    path2_within(RADIUS, SCALE)
}

/// Every 3-D kind, random parameters.
pub fn path3() -> impl Strategy<Value = Path3> {
    path3_within(RADIUS, SCALE)
}

/// Every planar kind, with radius (or `a`) and scale drawn from the given ranges.
pub fn path2_within(
    radius: std::ops::Range<f64>,
    scale: std::ops::Range<f64>,
) -> impl Strategy<Value = Path2> {
    prop_oneof![
        (center2(), radius.clone(), scale.clone(), PHASE)
            .prop_map(|(c, r, s, ph)| Path2::circle(c, r, s, ph).unwrap()),
        (center2(), direction2()).prop_map(|(c, d)| Path2::line(c, d).unwrap()),
        (center2(), radius.clone(), scale.clone(), PHASE)
            .prop_map(|(c, a, s, ph)| Path2::lemniscate(c, a, s, ph).unwrap()),
    ]
}

/// Every 3-D kind, with radius (or `a`) and scale drawn from the given ranges.
pub fn path3_within(
    radius: std::ops::Range<f64>,
    scale: std::ops::Range<f64>,
) -> impl Strategy<Value = Path3> {
    prop_oneof![
        (center3(), radius.clone(), scale.clone(), PHASE)
            .prop_map(|(c, r, s, ph)| Path3::circle(c, r, s, ph).unwrap()),
        (center3(), direction3()).prop_map(|(c, d)| Path3::line(c, d).unwrap()),
        (center3(), radius.clone(), scale.clone(), PHASE)
            .prop_map(|(c, a, s, ph)| Path3::lemniscate(c, a, s, ph).unwrap()),
        (center3(), radius, scale, -3.0..3.0f64, PHASE)
            .prop_map(|(c, r, s, k, ph)| Path3::helix(c, r, s, k, ph).unwrap()),
    ]
}

/// The parameter length over which the path bends (its `scale`; 1 for lines), used
/// to size finite-difference steps.
pub fn scale2(path: &Path2) -> f64 {
    match path {
        Path2::Circle(p) => p.scale(),
        Path2::Line(_) => 1.0,
        Path2::Lemniscate(p) => p.scale(),
    }
}

pub fn scale3(path: &Path3) -> f64 {
    match path {
        Path3::Circle(p) => p.scale(),
        Path3::Line(_) => 1.0,
        Path3::Lemniscate(p) => p.scale(),
        Path3::Helix(p) => p.scale(),
    }
}
