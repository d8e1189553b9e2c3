//! Separation metrics: the minimum pairwise distance of a step and the
//! violations of `d_safe`, found through the neighbour grid.

use crate::grid::NeighbourGrid;

/// The separation of the flock at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMetrics {
    /// The smallest distance between two agents (m), or `f64::INFINITY` when
    /// no pair is within the grid's radius (every pair is then farther apart
    /// than the radius; [`SafetyLayer::separation`](crate::SafetyLayer::separation)
    /// gives the exact value for a spread-out flock).
    pub min_distance: f64,
    /// The closest pair `(i, j)`, `i < j`, if any is within the radius (the
    /// first the grid meets among equally close pairs).
    pub closest: Option<(usize, usize)>,
    /// Pairs closer than `d_safe`.
    pub violations: usize,
}

/// No pair measured: an infinite distance, no closest pair, no violations.
impl Default for StepMetrics {
    fn default() -> Self {
        Self {
            min_distance: f64::INFINITY,
            closest: None,
            violations: 0,
        }
    }
}

impl StepMetrics {
    /// Measures the flock bucketed in `grid` against the safe distance
    /// `d_safe` (which must not exceed the grid's radius for the count to be
    /// complete). O(n) for bounded density, like the grid.
    #[must_use]
    pub fn measure(grid: &NeighbourGrid, d_safe: f64) -> Self {
        let d_safe2 = d_safe * d_safe;
        let mut metrics = Self::default();
        let mut min2 = f64::INFINITY;
        grid.for_each_pair(|i, j, d2| {
            // The first pair counts even if its squared distance overflowed
            // (coordinates beyond ~1e154 m, only reached by huge radii).
            if d2 < min2 || metrics.closest.is_none() {
                min2 = d2;
                metrics.closest = Some((i, j));
            }
            metrics.violations += usize::from(d2 < d_safe2);
        });
        metrics.min_distance = min2.sqrt();
        metrics
    }
}

/// The separation over a run: accumulate each step's [`StepMetrics`] with
/// [`SafetySummary::record`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetySummary {
    /// The smallest distance seen (m; infinite if no pair ever came within the radius).
    pub min_distance: f64,
    /// The step at which it was seen, and the pair.
    pub min_at: Option<(u64, usize, usize)>,
    /// Steps with at least one pair closer than `d_safe`.
    pub violating_steps: u64,
    /// Pair-steps closer than `d_safe` (a pair violating for ten steps counts ten).
    pub violations: u64,
    /// Steps recorded.
    pub steps: u64,
}

impl Default for SafetySummary {
    fn default() -> Self {
        Self {
            min_distance: f64::INFINITY,
            min_at: None,
            violating_steps: 0,
            violations: 0,
            steps: 0,
        }
    }
}

impl SafetySummary {
    /// Adds step `k`'s metrics.
    pub fn record(&mut self, k: u64, metrics: &StepMetrics) {
        if metrics.min_distance < self.min_distance {
            self.min_distance = metrics.min_distance;
            self.min_at = metrics.closest.map(|(i, j)| (k, i, j));
        }
        self.violating_steps += u64::from(metrics.violations > 0);
        self.violations += metrics.violations as u64;
        self.steps += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn min_distance_and_violations() {
        let mut grid = NeighbourGrid::new(2.0).unwrap();
        let positions = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.8, 0.0, 0.0),
            Vector3::new(5.0, 0.0, 0.0),
            Vector3::new(5.0, 0.5, 0.0),
            Vector3::new(5.0, 1.0, 0.0),
        ];
        grid.rebuild(&positions).unwrap();
        let m = StepMetrics::measure(&grid, 0.7);
        assert!((m.min_distance - 0.5).abs() < 1e-15);
        assert_eq!(m.closest, Some((2, 3)));
        // 0.5 (2–3) and 0.5 (3–4) are below 0.7; 0.8 and 1.0 are not.
        assert_eq!(m.violations, 2);
        let mut summary = SafetySummary::default();
        summary.record(0, &m);
        grid.rebuild(&positions[..3]).unwrap();
        let later = StepMetrics::measure(&grid, 0.7);
        assert!((later.min_distance - 0.8).abs() < 1e-15);
        summary.record(1, &later);
        assert_eq!(summary.min_at, Some((0, 2, 3)));
        assert_eq!(
            (summary.violating_steps, summary.violations, summary.steps),
            (1, 2, 2)
        );
        grid.rebuild(&positions[2..3]).unwrap();
        let alone = StepMetrics::measure(&grid, 0.7);
        assert_eq!((alone.min_distance, alone.closest), (f64::INFINITY, None));
    }
}
