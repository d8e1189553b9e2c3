//! The map between the law's collective thrust `T` (newtons, MATH.md §4) and the
//! normalised thrust `u ∈ [0, 1]` of MAVLink's `SET_ATTITUDE_TARGET.thrust`.
//!
//! ```text
//! u = h · T / (m g),        T = u · m g / h,        h = hover fraction
//! ```
//!
//! Linear through the origin and exact at hover: `T = m g ↔ u = h`. Full scale,
//! `u = 1`, is `T = m g / h`. [`ThrustMap::normalise`] clamps `u` into
//! `[u(T_min), min(1, u(T_max))]`, the scenario's thrust limits seen through the map.
//!
//! Calibration: `h` is the autopilot's own hover throttle (PX4 `MPC_THR_HOVER`,
//! ArduPilot `MOT_THST_HOVER`, both learnt in flight), and `m` the vehicle's
//! mass. Real motor curves are not linear (PX4 linearises them with
//! `THR_MDL_FAC`, ArduPilot with `MOT_THST_EXPO`); the map is exact at hover,
//! where a path-following flock spends its time. Without a given `h` the bridge
//! uses `h = m g / T_max` when the scenario limits thrust (so `u = T / T_max`:
//! the emulator then reproduces the scenario's `0 ≤ T ≤ T_max` exactly) and
//! [`DEFAULT_HOVER_FRACTION`] otherwise.

use flock_dynamics::QuadrotorLimits;

/// The hover fraction used when neither the caller nor the scenario's thrust
/// limit gives one (PX4's default `MPC_THR_HOVER`).
pub const DEFAULT_HOVER_FRACTION: f64 = 0.5;

/// Why a thrust map cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ThrustMapError {
    /// The hover fraction must lie in (0, 1].
    #[error("hover thrust fraction must be in (0, 1], got {0}")]
    HoverFraction(f64),
    /// `m g` must be positive and finite.
    #[error("hover thrust m g must be positive and finite, got {0} N")]
    HoverThrust(f64),
}

/// The linear map `u = h T / (m g)` between thrust in newtons and normalised
/// thrust, with the clamp of the scenario's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrustMap {
    hover_fraction: f64,
    hover_thrust: f64,
    min: f64,
    max: f64,
}

impl ThrustMap {
    /// The map with hover fraction `h` for a vehicle whose hover thrust is
    /// `m g` = `hover_thrust` newtons, clamped to `limits`' thrust range.
    ///
    /// # Errors
    /// [`ThrustMapError`] for `h ∉ (0, 1]` or a non-positive `m g`.
    pub fn new(
        hover_fraction: f64,
        hover_thrust: f64,
        limits: &QuadrotorLimits,
    ) -> Result<Self, ThrustMapError> {
        if !(hover_fraction.is_finite() && hover_fraction > 0.0 && hover_fraction <= 1.0) {
            return Err(ThrustMapError::HoverFraction(hover_fraction));
        }
        if !(hover_thrust.is_finite() && hover_thrust > 0.0) {
            return Err(ThrustMapError::HoverThrust(hover_thrust));
        }
        let scale = hover_fraction / hover_thrust;
        let min = (limits.thrust_min.max(0.0) * scale).min(1.0);
        let mut max = limits
            .thrust_max
            .map_or(1.0, |t| (t * scale).min(1.0))
            .max(min);
        // h = m g / T_max makes T_max full scale up to rounding.
        if (1.0 - max).abs() <= 4.0 * f64::EPSILON {
            max = 1.0;
        }
        Ok(Self {
            hover_fraction,
            hover_thrust,
            min,
            max,
        })
    }

    /// The bridge's default: `h = m g / T_max` when the limits bound thrust and
    /// `m g ≤ T_max`, else [`DEFAULT_HOVER_FRACTION`].
    ///
    /// # Errors
    /// As [`ThrustMap::new`].
    pub fn for_limits(hover_thrust: f64, limits: &QuadrotorLimits) -> Result<Self, ThrustMapError> {
        let h = match limits.thrust_max {
            Some(max) if max.is_finite() && max >= hover_thrust && hover_thrust > 0.0 => {
                hover_thrust / max
            }
            _ => DEFAULT_HOVER_FRACTION,
        };
        Self::new(h, hover_thrust, limits)
    }

    /// The hover fraction `h`.
    pub fn hover_fraction(&self) -> f64 {
        self.hover_fraction
    }

    /// The hover thrust `m g` (N).
    pub fn hover_thrust(&self) -> f64 {
        self.hover_thrust
    }

    /// The thrust (N) at `u = 1`, `m g / h`.
    pub fn full_scale(&self) -> f64 {
        self.hover_thrust / self.hover_fraction
    }

    /// The normalised range `[u_min, u_max] ⊆ [0, 1]` that `normalise` clamps to.
    pub fn range(&self) -> (f64, f64) {
        (self.min, self.max)
    }

    /// `u = h T / (m g)` clamped into [`range`](Self::range). A NaN stays NaN
    /// (the bridge then stops instead of sending a plausible value).
    #[inline]
    pub fn normalise(&self, thrust: f64) -> f64 {
        let u = thrust * (self.hover_fraction / self.hover_thrust);
        if u > self.max {
            self.max
        } else if u < self.min {
            self.min
        } else {
            u
        }
    }

    /// `T = u m g / h` (N), for `u` clamped into `[0, 1]` (what a vehicle does
    /// with an out-of-range setpoint); NaN stays NaN.
    #[inline]
    pub fn thrust(&self, normalised: f64) -> f64 {
        normalised.clamp(0.0, 1.0) * (self.hover_thrust / self.hover_fraction)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn thesis_limits() -> QuadrotorLimits {
        QuadrotorLimits::symmetric(20.0, 1.57).unwrap()
    }

    #[test]
    fn hover_maps_to_the_hover_fraction_and_back() {
        let mg = 0.65 * 9.81;
        let map = ThrustMap::new(0.4, mg, &thesis_limits()).unwrap();
        assert!((map.normalise(mg) - 0.4).abs() < 1e-15);
        assert!((map.thrust(0.4) - mg).abs() < 1e-12);
        assert!((map.full_scale() - mg / 0.4).abs() < 1e-12);
        // Linear: half the thrust, half the fraction.
        assert!((map.normalise(mg / 2.0) - 0.2).abs() < 1e-15);
        // Clamped at full scale (m g / 0.4 = 15.9 N < T_max = 20 N) and at 0.
        assert_eq!(map.normalise(19.0), 1.0);
        assert_eq!(map.normalise(-3.0), 0.0);
        assert_eq!(map.thrust(1.7), map.full_scale());
        assert_eq!(map.thrust(-0.1), 0.0);
        assert!(map.normalise(f64::NAN).is_nan());
        assert!(map.thrust(f64::NAN).is_nan());
    }

    #[test]
    fn default_makes_full_scale_the_thrust_limit() {
        let mg = 0.65 * 9.81;
        let map = ThrustMap::for_limits(mg, &thesis_limits()).unwrap();
        assert!((map.full_scale() - 20.0).abs() < 1e-12);
        assert!((map.normalise(10.0) - 0.5).abs() < 1e-15);
        assert_eq!(map.range(), (0.0, 1.0));
        // No thrust limit: PX4's default hover throttle.
        let unlimited = ThrustMap::for_limits(mg, &QuadrotorLimits::UNLIMITED).unwrap();
        assert_eq!(unlimited.hover_fraction(), DEFAULT_HOVER_FRACTION);
        // A thrust limit below hover cannot define the map: the default again.
        let weak = QuadrotorLimits::new(0.0, Some(3.0), Some(Vector3::repeat(1.0))).unwrap();
        assert_eq!(
            ThrustMap::for_limits(mg, &weak).unwrap().hover_fraction(),
            0.5
        );
    }

    #[test]
    fn limits_are_seen_through_the_map() {
        let mg = 5.0;
        let limits = QuadrotorLimits::new(1.0, Some(8.0), None).unwrap();
        let map = ThrustMap::new(0.5, mg, &limits).unwrap();
        assert_eq!(map.range(), (0.1, 0.8));
        assert_eq!(map.normalise(0.0), 0.1);
        assert_eq!(map.normalise(100.0), 0.8);
    }

    #[test]
    fn invalid_parameters_are_rejected() {
        let limits = thesis_limits();
        for h in [0.0, -0.2, 1.5, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                ThrustMap::new(h, 6.0, &limits),
                Err(ThrustMapError::HoverFraction(_))
            ));
        }
        assert!(matches!(
            ThrustMap::new(0.5, 0.0, &limits),
            Err(ThrustMapError::HoverThrust(_))
        ));
        assert_eq!(
            ThrustMap::new(2.0, 6.0, &limits).unwrap_err().to_string(),
            "hover thrust fraction must be in (0, 1], got 2"
        );
    }
}
