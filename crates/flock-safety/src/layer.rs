//! The safety layer of a whole flock: the grid and the filter together.

use nalgebra::Vector3;

use crate::error::SafetyError;
use crate::filter::{Filtered, Neighbour, SafetyFilter, SafetyParams};
use crate::grid::NeighbourGrid;
use crate::metrics::StepMetrics;

/// The per-step safety layer: a [`NeighbourGrid`] over the agents' controlled
/// points with the interaction radius of the [`SafetyFilter`].
///
/// Per step: [`SafetyLayer::update`] with every agent's position (O(n)), then
/// [`SafetyLayer::filter_agent`] for each agent with its own nominal velocity
/// (`&self`: agents may be filtered in parallel, in the same pass as their
/// control law), and [`SafetyLayer::metrics`] for the log.
/// [`SafetyLayer::filter_all`] does the three in sequence.
#[derive(Debug, Clone)]
pub struct SafetyLayer {
    filter: SafetyFilter,
    grid: NeighbourGrid,
}

impl SafetyLayer {
    /// A layer with validated parameters and an empty grid.
    ///
    /// # Errors
    /// As [`SafetyParams::validate`].
    pub fn new(params: SafetyParams) -> Result<Self, SafetyError> {
        let filter = SafetyFilter::new(params)?;
        let grid = NeighbourGrid::new(params.radius)?;
        Ok(Self { filter, grid })
    }

    /// The filter.
    #[inline]
    #[must_use]
    pub fn filter(&self) -> &SafetyFilter {
        &self.filter
    }

    /// The grid of the last [`SafetyLayer::update`].
    #[inline]
    #[must_use]
    pub fn grid(&self) -> &NeighbourGrid {
        &self.grid
    }

    /// Rebuckets the agents at `positions` (their controlled points).
    ///
    /// # Errors
    /// [`SafetyError::TooManyAgents`].
    pub fn update(&mut self, positions: &[Vector3<f64>]) -> Result<(), SafetyError> {
        self.grid.rebuild(positions)
    }

    /// Filters agent `i`'s nominal velocity `nominal` (`û_i`) against the
    /// agents within the radius at the last update (all cooperative: the
    /// reciprocal split needs only their positions) and the ground barrier.
    ///
    /// # Panics
    /// If `i` is not an agent of the last update.
    #[inline]
    #[must_use]
    pub fn filter_agent(&self, i: usize, nominal: Vector3<f64>) -> Filtered {
        let mut builder = self.filter.builder(self.grid.position(i), nominal);
        self.grid.for_each_neighbour(i, |_, position, _| {
            builder.add(&Neighbour::new(position));
        });
        builder.solve()
    }

    /// [`SafetyLayer::update`], then [`SafetyLayer::filter_agent`] for every
    /// agent into `out`.
    ///
    /// # Errors
    /// [`SafetyError::LengthMismatch`] when `nominal` or `out` do not have
    /// one entry per position; [`SafetyError::TooManyAgents`].
    pub fn filter_all(
        &mut self,
        positions: &[Vector3<f64>],
        nominal: &[Vector3<f64>],
        out: &mut [Filtered],
    ) -> Result<(), SafetyError> {
        let n = positions.len();
        for (key, got) in [("nominal", nominal.len()), ("out", out.len())] {
            if got != n {
                return Err(SafetyError::LengthMismatch {
                    key,
                    got,
                    expected: n,
                });
            }
        }
        self.update(positions)?;
        for (i, slot) in out.iter_mut().enumerate() {
            *slot = self.filter_agent(i, nominal[i]);
        }
        Ok(())
    }

    /// The separation at the last update against `d_safe`.
    #[must_use]
    pub fn metrics(&self) -> StepMetrics {
        StepMetrics::measure(&self.grid, self.filter.params().d_safe)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::FilterStatus;

    #[test]
    fn layer_matches_the_filter_with_explicit_neighbours() {
        let params = SafetyParams::new(1.0, 1.0, 3.0).unwrap();
        let mut layer = SafetyLayer::new(params).unwrap();
        // A contracting 3-D lattice, 1.2 m spacing (every pair safe at first).
        let positions: Vec<_> = (0..60)
            .map(|k| Vector3::new((k % 5) as f64, ((k / 5) % 4) as f64, (k / 20) as f64) * 1.2)
            .collect();
        let nominal: Vec<_> = positions.iter().map(|p| -p * 0.3).collect();
        let mut out = vec![Filtered::unchanged(Vector3::zeros()); 60];
        layer.filter_all(&positions, &nominal, &mut out).unwrap();
        let radius = params.radius;
        let mut active = 0;
        for i in 0..60 {
            let neighbours = (0..60)
                .filter(|&j| j != i && (positions[i] - positions[j]).norm() <= radius)
                .map(|j| Neighbour::new(positions[j]));
            let direct = layer.filter().filter(positions[i], nominal[i], neighbours);
            // Same constraints, possibly in another order: same QP solution.
            assert!(matches!(
                direct.status,
                FilterStatus::Nominal | FilterStatus::ClosedForm | FilterStatus::Solved(_)
            ));
            assert!(
                (direct.correction - out[i].correction).norm() < 1e-9,
                "{i}: {direct:?} vs {:?}",
                out[i]
            );
            active += usize::from(out[i].is_active());
        }
        assert!(active > 5, "{active}");
        assert!(matches!(
            layer.filter_all(&positions, &nominal[..3], &mut out),
            Err(SafetyError::LengthMismatch {
                key: "nominal",
                got: 3,
                expected: 60
            })
        ));
        let m = layer.metrics();
        assert!(m.min_distance.is_finite());
    }
}
