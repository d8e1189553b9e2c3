//! Uniform-grid neighbour search, rebuilt every step in O(n).

use nalgebra::Vector3;

use crate::error::SafetyError;

/// Cell side over the radius: 1 + 2⁻²⁰.
const CELL_MARGIN: f64 = 1.0 + 1.0 / 1_048_576.0;

/// Wide queries count their reach in units of `radius` times 1 + 2⁻²¹: half
/// the cell margin, so that a query radius a hair above `radius` (an agent
/// at the design speed, up to rounding) still scans only the 27 cells, and
/// the other half still absorbs rounding.
const QUERY_SLACK: f64 = 1.0 + 1.0 / 2_097_152.0;

/// Agents bucketed in a uniform grid of cubic cells of side `radius` (times `1 + 2⁻²⁰`, against rounding), for
/// finding every pair closer than `radius` in O(n) (for bounded density)
/// instead of O(n²).
///
/// **Layout.** [`NeighbourGrid::rebuild`] takes the bounding box of the
/// finite positions, cuts it into cells of side `radius`, and maps cell
/// `(cx, cy, cz)` (counted from the box's corner) to bucket
/// `(cx mod Pₓ) + Pₓ ((cy mod P_y) + P_y (cz mod P_z))`. The periods `P` are
/// the box's extent in cells when that grid has at most `max(2n, 27)` cells
/// (a dense grid: one cell per bucket), otherwise they are halved, largest
/// first, down to at least 3 (a grid folded onto a torus: far-apart cells
/// share buckets, which only adds candidates that the distance test rejects).
/// Because every period is at least 3, the 27 cells around any cell land in
/// 27 different buckets, so no pair is visited twice. A counting sort by
/// bucket (stable: agent order within a bucket) fills one flat array of
/// `(index, position)`; the buffers keep their capacity, so after the first
/// step a rebuild allocates nothing.
///
/// **Queries.** Every pair closer than `radius` lies in neighbouring cells,
/// so [`NeighbourGrid::for_each_neighbour`] scans the 27 cells around the
/// agent's and tests the distance: `|p_i − p_j|² ≤ radius²`.
/// [`NeighbourGrid::for_each_within`] answers the same question for any
/// other query radius, scanning as many cells as it needs (each bucket at
/// most once, also across the torus folds), and
/// [`NeighbourGrid::set_radius`] re-buckets the same agents with another
/// cell side. Agents with a non-finite coordinate are left out of the grid:
/// they have no neighbours and are nobody's neighbour.
#[derive(Debug, Clone, PartialEq)]
pub struct NeighbourGrid {
    radius: f64,
    inv_cell: f64,
    /// Bounding-box corner of the finite positions.
    origin: Vector3<f64>,
    /// Extent of the box in cells, per axis.
    extent: [usize; 3],
    /// Bucket periods per axis (each ≥ 3).
    period: [usize; 3],
    /// Per agent: its cell, or `None` for a non-finite position.
    cells: Vec<Option<[usize; 3]>>,
    /// `starts[b]..starts[b + 1]` are bucket `b`'s slots in `entries`.
    starts: Vec<u32>,
    /// `(agent, position)` sorted by bucket.
    entries: Vec<(u32, Vector3<f64>)>,
    /// Agent positions in agent order.
    positions: Vec<Vector3<f64>>,
}

impl NeighbourGrid {
    /// An empty grid for the interaction radius `radius` (m, positive,
    /// finite): the cell side, and the largest distance the queries report.
    ///
    /// # Errors
    /// [`SafetyError::NotPositive`].
    pub fn new(radius: f64) -> Result<Self, SafetyError> {
        check_radius(radius)?;
        Ok(Self {
            radius,
            // Cells a hair wider than the radius, so that rounding in the cell
            // and distance computations can never put a pair with computed
            // distance ≤ radius two cells apart (for coordinates below ~1e9 radii).
            inv_cell: 1.0 / (radius * CELL_MARGIN),
            origin: Vector3::zeros(),
            extent: [0; 3],
            period: [3; 3],
            cells: Vec::new(),
            starts: Vec::new(),
            entries: Vec::new(),
            positions: Vec::new(),
        })
    }

    /// The interaction radius (m), which is also the cell side.
    #[inline]
    #[must_use]
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The number of agents of the last rebuild.
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the last rebuild had no agents.
    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Agent `i`'s position at the last rebuild.
    ///
    /// # Panics
    /// If `i` is out of range (an indexing bug of the caller, not user input).
    #[inline]
    #[must_use]
    pub fn position(&self, i: usize) -> Vector3<f64> {
        self.positions[i]
    }

    /// The number of buckets (`Pₓ P_y P_z`) of the last rebuild.
    #[inline]
    #[must_use]
    pub fn buckets(&self) -> usize {
        self.period.iter().product()
    }

    /// Re-buckets the agents at `positions` (agent `i` at `positions[i]`), in
    /// O(n); no allocation once the buffers have grown to the flock's size.
    ///
    /// # Errors
    /// [`SafetyError::TooManyAgents`] beyond `u32::MAX − 1` agents.
    pub fn rebuild(&mut self, positions: &[Vector3<f64>]) -> Result<(), SafetyError> {
        let n = positions.len();
        if n >= u32::MAX as usize {
            return Err(SafetyError::TooManyAgents(n));
        }
        self.positions.clear();
        self.positions.extend_from_slice(positions);
        self.rebucket();
        Ok(())
    }

    /// [`NeighbourGrid::rebuild`] with a new interaction radius (m, positive,
    /// finite) in one pass: [`NeighbourGrid::set_radius`] without bucketing
    /// the old positions first.
    ///
    /// # Errors
    /// [`SafetyError::NotPositive`], [`SafetyError::TooManyAgents`].
    pub fn rebuild_with_radius(
        &mut self,
        positions: &[Vector3<f64>],
        radius: f64,
    ) -> Result<(), SafetyError> {
        check_radius(radius)?;
        if positions.len() >= u32::MAX as usize {
            return Err(SafetyError::TooManyAgents(positions.len()));
        }
        self.radius = radius;
        self.inv_cell = 1.0 / (radius * CELL_MARGIN);
        self.rebuild(positions)
    }

    /// Changes the interaction radius (m, positive, finite) and re-buckets
    /// the agents of the last rebuild with the new cell side, in O(n); the
    /// buffers keep their capacity (no allocation once they have grown to
    /// `n` agents: a rebuild reserves room for the most buckets any radius
    /// can need, `max(2n, 27)`). On error the grid is unchanged.
    ///
    /// # Errors
    /// [`SafetyError::NotPositive`].
    pub fn set_radius(&mut self, radius: f64) -> Result<(), SafetyError> {
        check_radius(radius)?;
        self.radius = radius;
        self.inv_cell = 1.0 / (radius * CELL_MARGIN);
        self.rebucket();
        Ok(())
    }

    /// Buckets `self.positions` with the current cell side.
    fn rebucket(&mut self) {
        let n = self.positions.len();
        // Bounding box of the finite positions.
        let finite = |p: &Vector3<f64>| p.iter().all(|c| c.is_finite());
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in self.positions.iter().filter(|p| finite(p)) {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if lo.x > hi.x {
            // No finite position at all.
            lo = Vector3::zeros();
            hi = Vector3::zeros();
        }
        self.origin = lo;
        for axis in 0..3 {
            // Cells spanned, saturating for absurd spreads (the fold below
            // brings the periods down anyway).
            let span = ((hi[axis] - lo[axis]) * self.inv_cell).floor();
            self.extent[axis] = if span < 1e15 {
                span as usize + 1
            } else {
                1 << 50
            };
        }
        let budget = (2 * n).max(27);
        self.period = fold_periods(self.extent, budget);
        let buckets = self.buckets();

        // Cell of each agent, then a counting sort by bucket.
        self.cells.clear();
        self.starts.clear();
        // Room for any radius's bucket count (≤ budget), so that `set_radius`
        // does not allocate either.
        self.starts.reserve(budget + 1);
        self.starts.resize(buckets + 1, 0);
        for k in 0..n {
            let p = self.positions[k];
            let cell = finite(&p).then(|| self.cell_of(&p));
            if let Some(c) = cell {
                let b = self.bucket(c);
                self.starts[b + 1] += 1;
            }
            self.cells.push(cell);
        }
        for b in 0..buckets {
            self.starts[b + 1] += self.starts[b];
        }
        let filled = self.starts[buckets] as usize;
        self.entries.clear();
        self.entries.resize(filled, (u32::MAX, Vector3::zeros()));
        // `starts[b]` is used as the insertion cursor of bucket b, then restored.
        for (i, (cell, p)) in self.cells.iter().zip(&self.positions).enumerate() {
            if let Some(c) = cell {
                let b = self.bucket(*c);
                let slot = self.starts[b] as usize;
                self.entries[slot] = (i as u32, *p);
                self.starts[b] += 1;
            }
        }
        for b in (1..=buckets).rev() {
            self.starts[b] = self.starts[b - 1];
        }
        self.starts[0] = 0;
    }

    /// The cell of a finite point (clamped into the box).
    #[inline]
    fn cell_of(&self, p: &Vector3<f64>) -> [usize; 3] {
        let mut cell = [0; 3];
        for axis in 0..3 {
            let c = ((p[axis] - self.origin[axis]) * self.inv_cell).floor();
            // Negative (outside the box) saturates to 0 and NaN to 0; both are
            // handled by the callers' range checks.
            cell[axis] = (c.max(0.0) as usize).min(self.extent[axis] - 1);
        }
        cell
    }

    #[inline]
    fn bucket(&self, cell: [usize; 3]) -> usize {
        let [px, py, pz] = self.period;
        cell[0] % px + px * (cell[1] % py + py * (cell[2] % pz))
    }

    /// Calls `f(j, p_j, |p_i − p_j|²)` for every agent `j ≠ i` with
    /// `|p_i − p_j| ≤ radius`, in a deterministic order (by bucket, then agent
    /// index). Nothing for an agent with a non-finite position.
    #[inline]
    pub fn for_each_neighbour(&self, i: usize, mut f: impl FnMut(usize, Vector3<f64>, f64)) {
        let Some(cell) = self.cells.get(i).copied().flatten() else {
            return;
        };
        let p = self.positions[i];
        self.scan(cell, &p, |j, q, d2| {
            if j != i {
                f(j, q, d2);
            }
        });
    }

    /// Calls `f(j, p_j, |p_i − p_j|²)` for every agent `j ≠ i` with
    /// `|p_i − p_j|² ≤ radius²`, each exactly once, for **any** query
    /// `radius` (m), also one larger than the grid's. It scans the
    /// `k = ⌈radius / (R (1 + 2⁻²¹))⌉` cells on either side of the agent's
    /// along each axis, `R` = [`NeighbourGrid::radius`], clipped to the
    /// bounding box; on an axis where that span reaches the torus period it
    /// scans every bucket index of the axis once. The order is deterministic:
    /// by bucket (z, then y, then x, in the order the span crosses them), then
    /// agent index.
    ///
    /// Nothing for an agent with a non-finite position, nor for a negative or
    /// NaN `radius`; `radius = 0` reports the agents at exactly `p_i`.
    ///
    /// Cost: the agents in the scanned buckets, `(2k + 1)³` cells for bounded
    /// density (27 up to a hair above `R`), at most every finite agent. No
    /// allocation.
    pub fn for_each_within(
        &self,
        i: usize,
        radius: f64,
        mut f: impl FnMut(usize, Vector3<f64>, f64),
    ) {
        let Some(cell) = self.cells.get(i).copied().flatten() else {
            return;
        };
        if radius.is_nan() || radius < 0.0 {
            return;
        }
        let p = self.positions[i];
        let r2 = radius * radius;
        let reach = self.reach(radius);
        let axis = |a: usize| axis_runs(cell[a], reach, self.extent[a], self.period[a]);
        let ((xs, nx), (ys, ny), (zs, nz)) = (axis(0), axis(1), axis(2));
        let [px, py, _] = self.period;
        for &(z0, z1) in &zs[..nz] {
            for wz in z0..=z1 {
                for &(y0, y1) in &ys[..ny] {
                    for wy in y0..=y1 {
                        let base = px * (wy + py * wz);
                        // A run along x is a contiguous run of `entries`.
                        for &(x0, x1) in &xs[..nx] {
                            let start = self.starts[base + x0] as usize;
                            let end = self.starts[base + x1 + 1] as usize;
                            for &(j, q) in &self.entries[start..end] {
                                let j = j as usize;
                                if j == i {
                                    continue;
                                }
                                let d2 = (q - p).norm_squared();
                                if d2 <= r2 {
                                    f(j, q, d2);
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    /// The cells a query of `radius` (≥ 0) scans on either side of the
    /// agent's. A pair within `k R (1 + 2⁻²¹)` lies at most `k` cells apart
    /// per axis: the cells are wider still, by `k 2⁻²¹` cells at least, which
    /// absorbs rounding as for the 27-cell stencil. The cast saturates for
    /// huge or infinite radii.
    #[inline]
    fn reach(&self, radius: f64) -> usize {
        (radius / (self.radius * QUERY_SLACK)).ceil() as usize
    }

    /// The positions of the last rebuild, in agent order.
    #[inline]
    pub(crate) fn positions(&self) -> &[Vector3<f64>] {
        &self.positions
    }

    /// The number of agents with a finite position at the last rebuild.
    #[inline]
    pub(crate) fn finite_len(&self) -> usize {
        self.entries.len()
    }

    /// The capacities of the buffers (for tests of allocation).
    #[cfg(test)]
    pub(crate) fn capacities(&self) -> [usize; 4] {
        [
            self.cells.capacity(),
            self.starts.capacity(),
            self.entries.capacity(),
            self.positions.capacity(),
        ]
    }

    /// Calls `f(j, p_j, |p − p_j|²)` for every agent within `radius` of the
    /// point `p` (which need not be an agent).
    pub fn for_each_near(&self, p: &Vector3<f64>, f: impl FnMut(usize, Vector3<f64>, f64)) {
        if !p.iter().all(|c| c.is_finite()) || self.entries.is_empty() {
            return;
        }
        // A point outside the box still has neighbours in the boundary cells;
        // any cell beyond the box's first layer outside is empty.
        let mut cell = [0; 3];
        for axis in 0..3 {
            let c = ((p[axis] - self.origin[axis]) * self.inv_cell).floor();
            if c < -1.0 || c > self.extent[axis] as f64 {
                return;
            }
            // Shifted by one so the layer just outside the box is representable.
            cell[axis] = (c + 1.0) as usize;
        }
        self.scan_shifted(cell, p, None, f);
    }

    /// Calls `f(i, j, |p_i − p_j|²)` once for every pair `i < j` with
    /// `|p_i − p_j| ≤ radius`. Each agent scans its own cell (partners of
    /// larger index) and the 13 cells "after" it: every pair is tested once.
    pub fn for_each_pair(&self, mut f: impl FnMut(usize, usize, f64)) {
        for (i, cell) in self.cells.iter().enumerate() {
            if let Some(c) = cell {
                let p = self.positions[i];
                let shifted = [c[0] + 1, c[1] + 1, c[2] + 1];
                self.scan_shifted(shifted, &p, Some(i), |j, _, d2| f(i.min(j), i.max(j), d2));
            }
        }
    }

    /// The 27 cells around `cell` (an agent's cell, inside the box).
    #[inline]
    fn scan(&self, cell: [usize; 3], p: &Vector3<f64>, f: impl FnMut(usize, Vector3<f64>, f64)) {
        self.scan_shifted([cell[0] + 1, cell[1] + 1, cell[2] + 1], p, None, f);
    }

    /// The cells around the cell `shifted − (1, 1, 1)` that lie in the box:
    /// all 27, or with `half = Some(i)` the 13 after it in (z, y, x) order plus
    /// its own cell's agents of index above `i`.
    ///
    /// The three cells of a row along x are consecutive buckets (unless the row
    /// crosses a fold of the torus), so a row is one contiguous run of
    /// `entries`: 9 runs per query instead of 27 bucket look-ups.
    #[inline]
    fn scan_shifted(
        &self,
        shifted: [usize; 3],
        p: &Vector3<f64>,
        half: Option<usize>,
        mut f: impl FnMut(usize, Vector3<f64>, f64),
    ) {
        let r2 = self.radius * self.radius;
        let mut visit = |first_bucket: usize, last_bucket: usize, after: Option<usize>| {
            let start = self.starts[first_bucket] as usize;
            let end = self.starts[last_bucket + 1] as usize;
            for &(j, q) in &self.entries[start..end] {
                if after.is_some_and(|i| j as usize <= i) {
                    continue;
                }
                let d2 = (q - p).norm_squared();
                if d2 <= r2 {
                    f(j as usize, q, d2);
                }
            }
        };
        // Rows: wrapped y and z offsets (× strides) of the cells shifted − 2 + d in
        // the box, one `%` per axis.
        let [px, py, pz] = self.period;
        let strides = [px, px * py];
        let mut rows = [[usize::MAX; 3]; 2];
        for (k, axis) in [1, 2].into_iter().enumerate() {
            let period = [py, pz][k];
            let first = shifted[axis] as isize - 2;
            let mut wrapped = first.max(0) as usize % period;
            for (d, term) in rows[k].iter_mut().enumerate() {
                let c = first + d as isize;
                if c < 0 {
                    continue;
                }
                if c as usize >= self.extent[axis] {
                    break;
                }
                *term = wrapped * strides[k];
                wrapped += 1;
                if wrapped == period {
                    wrapped = 0;
                }
            }
        }
        // The x run of the cells cx − 1 ..= cx + 1 clipped to the box (cx may be −1
        // or the extent for a point just outside), and the own cell's bucket column.
        let cx = shifted[0] as isize - 1;
        let x_lo = (cx - 1).max(0);
        let x_hi = (cx + 1).min(self.extent[0] as isize - 1);
        if x_lo > x_hi {
            return;
        }
        let own_x = (cx >= 0 && (cx as usize) < self.extent[0]).then(|| cx as usize % px);
        for (dz, &tz) in rows[1].iter().enumerate() {
            if tz == usize::MAX {
                continue;
            }
            for (dy, &ty) in rows[0].iter().enumerate() {
                if ty == usize::MAX {
                    continue;
                }
                let base = ty + tz;
                let (lo, hi) = match (half, (dz, dy).cmp(&(1, 1))) {
                    (Some(_), std::cmp::Ordering::Less) => continue,
                    // Centre row, half stencil: the own cell (partners above i),
                    // then the cell after it.
                    (Some(i), std::cmp::Ordering::Equal) => {
                        if let Some(w) = own_x {
                            visit(base + w, base + w, Some(i));
                        }
                        (cx + 1, x_hi)
                    }
                    _ => (x_lo, x_hi),
                };
                if lo > hi {
                    continue;
                }
                let w_lo = lo as usize % px;
                let count = (hi - lo + 1) as usize;
                if w_lo + count <= px {
                    visit(base + w_lo, base + w_lo + count - 1, None);
                } else {
                    // The row crosses a fold of the torus: two runs.
                    visit(base + w_lo, base + px - 1, None);
                    visit(base, base + (w_lo + count - px) - 1, None);
                }
            }
        }
    }
}

fn check_radius(radius: f64) -> Result<(), SafetyError> {
    if radius.is_finite() && radius > 0.0 {
        Ok(())
    } else {
        Err(SafetyError::NotPositive {
            key: "radius",
            value: radius,
        })
    }
}

/// The bucket indices along one axis of the cells `c − reach ..= c + reach`
/// clipped to the box (`0..extent`, which holds `c`), as at most two runs
/// `(first, last)` of consecutive indices modulo `period`, every index at
/// most once: the whole period when the clipped span reaches it (the torus
/// would bring the scan back to buckets already visited), else the span's
/// residues, split in two where it crosses a fold.
fn axis_runs(c: usize, reach: usize, extent: usize, period: usize) -> ([(usize, usize); 2], usize) {
    let lo = c.saturating_sub(reach);
    let hi = c.saturating_add(reach).min(extent.saturating_sub(1)).max(c);
    let count = hi - lo + 1;
    if count >= period {
        return ([(0, period - 1), (0, 0)], 1);
    }
    let first = lo % period;
    if first + count <= period {
        ([(first, first + count - 1), (0, 0)], 1)
    } else {
        ([(first, period - 1), (0, first + count - period - 1)], 2)
    }
}

/// Bucket periods: the extents if their product fits the budget, else the
/// largest halved (rounding up, never below 3) until it does.
fn fold_periods(extent: [usize; 3], budget: usize) -> [usize; 3] {
    let mut period = extent.map(|e| e.max(3));
    let product = |p: &[usize; 3]| p.iter().fold(1usize, |acc, &x| acc.saturating_mul(x));
    while product(&period) > budget {
        let (axis, _) = period
            .iter()
            .enumerate()
            .max_by_key(|&(_, &p)| p)
            .unwrap_or((0, &3));
        if period[axis] <= 3 {
            break;
        }
        period[axis] = period[axis].div_ceil(2).max(3);
    }
    period
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute_pairs(positions: &[Vector3<f64>], radius: f64) -> Vec<(usize, usize)> {
        let mut pairs = Vec::new();
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                if (positions[i] - positions[j]).norm_squared() <= radius * radius {
                    pairs.push((i, j));
                }
            }
        }
        pairs
    }

    fn grid_pairs(grid: &NeighbourGrid) -> Vec<(usize, usize)> {
        let mut pairs = Vec::new();
        grid.for_each_pair(|i, j, d2| {
            assert!((d2 - (grid.position(i) - grid.position(j)).norm_squared()).abs() == 0.0);
            pairs.push((i, j));
        });
        pairs.sort_unstable();
        pairs
    }

    #[test]
    fn validation_and_empty() {
        assert!(NeighbourGrid::new(0.0).is_err());
        assert!(NeighbourGrid::new(f64::NAN).is_err());
        let mut grid = NeighbourGrid::new(1.0).unwrap();
        grid.rebuild(&[]).unwrap();
        assert!(grid.is_empty());
        grid.for_each_pair(|_, _, _| unreachable!());
        grid.for_each_near(&Vector3::zeros(), |_, _, _| unreachable!());
    }

    #[test]
    fn periods_fold_to_the_budget_and_stay_at_least_three() {
        assert_eq!(fold_periods([10, 10, 1], 300), [10, 10, 3]);
        // 300 > 200: the largest (last of equals) halves.
        assert_eq!(fold_periods([10, 10, 1], 200), [10, 5, 3]);
        assert_eq!(fold_periods([1000, 10, 1], 200), [8, 5, 3]);
        let p = fold_periods([1 << 50, 1 << 50, 1 << 50], 2 * 100_000);
        assert!(p.iter().all(|&x| x >= 3));
        assert!(p.iter().product::<usize>() <= 200_000);
        assert_eq!(fold_periods([1, 1, 1], 27), [3, 3, 3]);
    }

    #[test]
    fn non_finite_agents_are_left_out() {
        let mut grid = NeighbourGrid::new(1.0).unwrap();
        let positions = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(f64::NAN, 0.0, 0.0),
            Vector3::new(0.5, 0.0, 0.0),
            Vector3::new(f64::INFINITY, 0.0, 0.0),
        ];
        grid.rebuild(&positions).unwrap();
        assert_eq!(grid_pairs(&grid), vec![(0, 2)]);
        grid.for_each_neighbour(1, |_, _, _| unreachable!());
    }

    #[test]
    fn spread_out_flock_folds_without_losing_pairs() {
        // Clusters 1e6 m apart: the torus folds them onto shared buckets.
        let mut positions = Vec::new();
        for c in 0..50 {
            let centre = Vector3::new(1e6 * c as f64, -3e5 * c as f64, 10.0 * c as f64);
            for k in 0..6 {
                let a = k as f64;
                positions.push(centre + Vector3::new(0.3 * a, 0.2 * a.sin(), -0.1 * a));
            }
        }
        let mut grid = NeighbourGrid::new(1.0).unwrap();
        grid.rebuild(&positions).unwrap();
        assert!(grid.buckets() <= 2 * positions.len());
        assert!(grid_pairs(&grid) == brute_pairs(&positions, 1.0));
    }

    #[test]
    fn rebuild_reuses_buffers() {
        let mut grid = NeighbourGrid::new(2.0).unwrap();
        let positions: Vec<_> = (0..1000)
            .map(|i| Vector3::new((i % 37) as f64, (i / 37) as f64 * 0.7, 0.0))
            .collect();
        grid.rebuild(&positions).unwrap();
        let capacity = (
            grid.entries.capacity(),
            grid.starts.capacity(),
            grid.cells.capacity(),
        );
        let shifted: Vec<_> = positions
            .iter()
            .map(|p| p + Vector3::new(0.3, -0.2, 0.1))
            .collect();
        grid.rebuild(&shifted).unwrap();
        assert_eq!(
            capacity,
            (
                grid.entries.capacity(),
                grid.starts.capacity(),
                grid.cells.capacity()
            )
        );
        let (g, b) = (grid_pairs(&grid), brute_pairs(&shifted, 2.0));
        let missing: Vec<_> = b.iter().filter(|p| !g.contains(p)).take(5).collect();
        let extra: Vec<_> = g.iter().filter(|p| !b.contains(p)).take(5).collect();
        assert!(
            missing.is_empty() && extra.is_empty(),
            "missing {missing:?} extra {extra:?} {} {}",
            g.len(),
            b.len()
        );
    }

    /// Agent `i`'s neighbours within `radius` by `for_each_within`, sorted
    /// (duplicates kept, so a twice-visited agent shows).
    fn within(grid: &NeighbourGrid, i: usize, radius: f64) -> Vec<usize> {
        let mut found = Vec::new();
        grid.for_each_within(i, radius, |j, q, d2| {
            assert_eq!(q, grid.position(j));
            assert_eq!(d2, (q - grid.position(i)).norm_squared());
            found.push(j);
        });
        found.sort_unstable();
        found
    }

    fn brute_within(positions: &[Vector3<f64>], i: usize, radius: f64) -> Vec<usize> {
        (0..positions.len())
            .filter(|&j| j != i && (positions[i] - positions[j]).norm_squared() <= radius * radius)
            .collect()
    }

    #[test]
    fn wide_queries_cross_the_folds_once() {
        // Clusters 1e6 m apart fold onto shared buckets; a query reaching
        // further than the periods must still visit each bucket once.
        let mut positions = Vec::new();
        for c in 0..40 {
            let centre = Vector3::new(1e6 * (c % 7) as f64, -3e5 * (c / 7) as f64, 2.0 * c as f64);
            for k in 0..5 {
                let a = k as f64;
                positions.push(centre + Vector3::new(0.9 * a, 0.4 * a.sin(), -0.3 * a));
            }
        }
        positions.push(Vector3::new(f64::NAN, 0.0, 0.0));
        let mut grid = NeighbourGrid::new(1.0).unwrap();
        grid.rebuild(&positions).unwrap();
        assert!(grid.buckets() < 1000, "{}", grid.buckets());
        for radius in [0.0, 0.5, 1.0, 3.7, 40.0, 3e5, 1.1e6, 1e7, f64::INFINITY] {
            for i in [0, 3, 77, 199] {
                assert_eq!(
                    within(&grid, i, radius),
                    brute_within(&positions, i, radius),
                    "{radius} {i}"
                );
            }
        }
        // Everyone within an infinite radius (except the NaN agent and itself).
        assert_eq!(within(&grid, 0, f64::INFINITY).len(), positions.len() - 2);
        grid.for_each_within(200, 1e9, |_, _, _| unreachable!());
        grid.for_each_within(0, -1.0, |_, _, _| unreachable!());
        grid.for_each_within(0, f64::NAN, |_, _, _| unreachable!());
        grid.for_each_within(1000, 1.0, |_, _, _| unreachable!());
        // Coincident agents at radius 0.
        grid.rebuild(&[Vector3::zeros(), Vector3::x(), Vector3::zeros()])
            .unwrap();
        assert_eq!(within(&grid, 0, 0.0), vec![2]);
    }

    #[test]
    fn a_hair_above_the_radius_still_scans_27_cells() {
        let grid = NeighbourGrid::new(2.5).unwrap();
        assert_eq!(grid.reach(0.0), 0);
        assert_eq!(grid.reach(1e-9), 1);
        assert_eq!(grid.reach(2.5), 1);
        assert_eq!(grid.reach(2.5 * (1.0 + 1e-9)), 1);
        assert_eq!(grid.reach(2.5 * 1.001), 2);
        assert_eq!(grid.reach(5.0), 2);
        assert_eq!(grid.reach(25.0), 10);
        assert_eq!(grid.reach(f64::INFINITY), usize::MAX);
        // An agent at the design speed up to rounding (a saturated nominal
        // velocity's norm) gets an own radius within a few ulps of R.
        let params = crate::SafetyParams::new(1.0, 2.0, 3.0).unwrap();
        let grid = NeighbourGrid::new(params.radius).unwrap();
        for ulps in 0..8 {
            let speed = f64::from_bits(3.0f64.to_bits() + ulps);
            let own = crate::SafetyParams::radius_for(1.0, 1.0, speed);
            assert_eq!(grid.reach(own), 1, "{ulps} {own}");
        }
    }

    #[test]
    fn queries_just_beyond_a_cell_boundary() {
        // Pairs at distances around R and 2R along each axis, far from the
        // origin (rounding), queried at exactly those distances.
        let gaps = [
            1.0,
            1.0 + 1e-12,
            QUERY_SLACK,
            1.0 + 1.0 / 1_048_576.0,
            1.0 + 3e-6,
            2.0,
            2.0 * QUERY_SLACK,
            2.0 + 1e-5,
        ];
        for offset in [0.0, 1e6 + 0.37] {
            for axis in 0..3 {
                let mut positions = vec![Vector3::repeat(offset)];
                for &gap in &gaps {
                    let mut p = Vector3::repeat(offset);
                    p[axis] += gap;
                    positions.push(p);
                    p[axis] = offset - gap;
                    positions.push(p);
                }
                let mut grid = NeighbourGrid::new(1.0).unwrap();
                grid.rebuild(&positions).unwrap();
                for i in 0..positions.len() {
                    for &gap in &gaps {
                        let radius = (positions[i] - positions[(i + 3) % positions.len()]).norm();
                        for r in [gap, radius] {
                            assert_eq!(within(&grid, i, r), brute_within(&positions, i, r));
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn set_radius_rebuckets_like_a_new_grid() {
        let positions: Vec<_> = (0..500)
            .map(|i| {
                let a = i as f64;
                Vector3::new(
                    40.0 * (0.37 * a).sin(),
                    25.0 * (0.11 * a).cos(),
                    (0.05 * a).sin(),
                )
            })
            .collect();
        let mut grid = NeighbourGrid::new(0.5).unwrap();
        grid.rebuild(&positions).unwrap();
        let capacity = (
            grid.entries.capacity(),
            grid.starts.capacity(),
            grid.cells.capacity(),
        );
        for radius in [1.0, 4.0, 0.25, 60.0, 0.5] {
            grid.set_radius(radius).unwrap();
            let mut fresh = NeighbourGrid::new(radius).unwrap();
            fresh.rebuild(&positions).unwrap();
            assert_eq!(grid, fresh);
            assert_eq!(grid_pairs(&grid), brute_pairs(&positions, radius));
            assert_eq!(
                capacity,
                (
                    grid.entries.capacity(),
                    grid.starts.capacity(),
                    grid.cells.capacity()
                )
            );
        }
        assert!(matches!(
            grid.set_radius(0.0),
            Err(SafetyError::NotPositive { key: "radius", .. })
        ));
        assert!(grid.set_radius(f64::INFINITY).is_err());
        assert_eq!(grid.radius(), 0.5);
    }

    fn cloud() -> impl Strategy<Value = (Vec<Vector3<f64>>, f64)> {
        (
            prop::collection::vec(prop::array::uniform3(-20.0f64..20.0), 0..300),
            0.1f64..8.0,
            prop::array::uniform3(0.05f64..1.0),
        )
            .prop_map(|(points, radius, squash)| {
                // Squashed clouds (planar, linear) exercise thin boxes.
                let positions = points
                    .into_iter()
                    .map(|p| Vector3::new(p[0] * squash[0], p[1] * squash[1], p[2] * squash[2]))
                    .collect();
                (positions, radius)
            })
    }

    proptest! {
        /// The grid finds exactly the pairs the O(n²) search finds, each once.
        #[test]
        fn pairs_match_brute_force((positions, radius) in cloud()) {
            let mut grid = NeighbourGrid::new(radius).unwrap();
            grid.rebuild(&positions).unwrap();
            prop_assert_eq!(grid_pairs(&grid), brute_pairs(&positions, radius));
            // Per agent, too (symmetric, no self, no duplicates).
            for i in 0..positions.len() {
                let mut mine = Vec::new();
                grid.for_each_neighbour(i, |j, q, _| { assert_eq!(q, positions[j]); mine.push(j) });
                mine.sort_unstable();
                let expected: Vec<usize> = (0..positions.len())
                    .filter(|&j| j != i && (positions[i] - positions[j]).norm_squared() <= radius * radius)
                    .collect();
                prop_assert_eq!(mine, expected);
            }
        }

        /// `for_each_within` at radii from 0.1 to 20 cells finds exactly the
        /// agents the O(n²) search finds, each once (also on folded grids:
        /// small radii over the 40 m clouds fold the torus).
        #[test]
        fn within_queries_match_brute_force(
            (positions, radius) in cloud(),
            factors in prop::collection::vec(0.1f64..20.0, 1..4),
            nan in prop::option::of(0usize..300),
        ) {
            let mut positions = positions;
            if let Some(k) = nan.filter(|&k| k < positions.len()) {
                positions[k].y = f64::NAN;
            }
            let mut grid = NeighbourGrid::new(radius).unwrap();
            grid.rebuild(&positions).unwrap();
            for factor in factors {
                let query = factor * radius;
                for i in 0..positions.len() {
                    prop_assert_eq!(within(&grid, i, query), brute_within(&positions, i, query));
                }
            }
        }

        /// Point queries, also from outside the bounding box.
        #[test]
        fn point_queries_match_brute_force(
            (positions, radius) in cloud(),
            probe in prop::array::uniform3(-30.0f64..30.0),
        ) {
            let mut grid = NeighbourGrid::new(radius).unwrap();
            grid.rebuild(&positions).unwrap();
            let p = Vector3::from(probe);
            let mut found = Vec::new();
            grid.for_each_near(&p, |j, _, _| found.push(j));
            found.sort_unstable();
            let expected: Vec<usize> = (0..positions.len())
                .filter(|&j| (positions[j] - p).norm_squared() <= radius * radius)
                .collect();
            prop_assert_eq!(found, expected);
        }
    }
}

#[cfg(test)]
mod large {
    use super::*;

    /// 100,000 agents: the grid's pairs agree with a sort-and-sweep along x (a
    /// different O(n log n) algorithm), and the rebuild allocates nothing the
    /// second time.
    #[test]
    fn hundred_thousand_agents_match_sort_and_sweep() {
        let n = 100_000;
        let mut seed: u64 = 7;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let positions: Vec<_> = (0..n)
            .map(|_| Vector3::new(400.0 * next(), 400.0 * next(), -30.0 * next()))
            .collect();
        let radius = 2.5;
        let mut grid = NeighbourGrid::new(radius).unwrap();
        grid.rebuild(&positions).unwrap();
        let capacity = grid.entries.capacity();
        grid.rebuild(&positions).unwrap();
        assert_eq!(grid.entries.capacity(), capacity);
        let mut pairs = Vec::new();
        grid.for_each_pair(|i, j, _| pairs.push((i, j)));
        pairs.sort_unstable();

        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| positions[a].x.total_cmp(&positions[b].x));
        let mut swept = Vec::new();
        for (k, &i) in order.iter().enumerate() {
            for &j in &order[k + 1..] {
                if positions[j].x - positions[i].x > radius {
                    break;
                }
                if (positions[i] - positions[j]).norm_squared() <= radius * radius {
                    swept.push((i.min(j), i.max(j)));
                }
            }
        }
        swept.sort_unstable();
        assert!(pairs.len() > 10_000, "{}", pairs.len());
        assert!(pairs == swept, "{} vs {} pairs", pairs.len(), swept.len());
    }
}
