//! Geometry before drawing: axis-space transform, decimation, clipping and
//! pixel de-duplication. All of it is deterministic: it depends only on the
//! input values and their order.

use std::collections::HashSet;

/// A point in axis space; `None` marks a point the axes cannot show (a gap).
pub(crate) type Slot = Option<(f64, f64)>;

/// The view rectangle in axis space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rect {
    pub(crate) x0: f64,
    pub(crate) x1: f64,
    pub(crate) y0: f64,
    pub(crate) y1: f64,
}

impl Rect {
    fn contains(&self, (x, y): (f64, f64)) -> bool {
        x >= self.x0 && x <= self.x1 && y >= self.y0 && y <= self.y1
    }
}

/// Bounds `(min, max)` of the `Some` values of one coordinate.
pub(crate) fn bounds<'a>(
    slots: impl IntoIterator<Item = &'a Slot>,
    coord: impl Fn((f64, f64)) -> f64,
) -> Option<(f64, f64)> {
    slots
        .into_iter()
        .flatten()
        .map(|p| coord(*p))
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Extrema-preserving decimation to at most `max_points + 2` slots.
///
/// The slots are cut into `(max_points - 2) / 4` buckets of consecutive
/// indices; from each bucket we keep the points with the smallest and
/// largest x and y (at most four, in their original order) and its first
/// gap, plus the very first and last slot. For a time series this keeps the
/// min/max envelope; for an XY trajectory it keeps the extent in both
/// directions, so ranges and visible excursions are unchanged.
pub(crate) fn decimate(slots: &[Slot], max_points: usize) -> Vec<Slot> {
    let max_points = max_points.max(16);
    if slots.len() <= max_points {
        return slots.to_vec();
    }
    let buckets = (max_points - 2) / 4;
    let size = slots.len().div_ceil(buckets);
    let mut keep = vec![false; slots.len()];
    keep[0] = true;
    keep[slots.len() - 1] = true;
    for (b, chunk) in slots.chunks(size).enumerate() {
        let base = b * size;
        let mut extremes: [Option<(usize, f64)>; 4] = [None; 4];
        let mut gap = None;
        for (i, slot) in chunk.iter().enumerate() {
            let Some((x, y)) = *slot else {
                gap.get_or_insert(i);
                continue;
            };
            // min x, max x, min y, max y: strict comparisons keep the first.
            for (e, (v, smaller)) in
                extremes
                    .iter_mut()
                    .zip([(x, true), (x, false), (y, true), (y, false)])
            {
                let better = match e {
                    None => true,
                    Some((_, best)) if smaller => v < *best,
                    Some((_, best)) => v > *best,
                };
                if better {
                    *e = Some((i, v));
                }
            }
        }
        for i in extremes.iter().flatten().map(|(i, _)| *i).chain(gap) {
            keep[base + i] = true;
        }
    }
    slots
        .iter()
        .zip(keep)
        .filter_map(|(s, k)| k.then_some(*s))
        .collect()
}

/// Every k-th shown point, k chosen so that at most `max_markers` remain.
pub(crate) fn thin_markers(slots: &[Slot], max_markers: usize) -> Vec<(f64, f64)> {
    let points: Vec<_> = slots.iter().flatten().copied().collect();
    let stride = points.len().div_ceil(max_markers.max(1)).max(1);
    points.into_iter().step_by(stride).collect()
}

/// Splits at gaps into runs of consecutive shown points.
pub(crate) fn runs(slots: &[Slot]) -> Vec<Vec<(f64, f64)>> {
    slots
        .split(Option::is_none)
        .filter(|r| !r.is_empty())
        .map(|r| r.iter().flatten().copied().collect())
        .collect()
}

/// Liang–Barsky: the parameters `t0 ≤ t1` in `[0, 1]` of the part of
/// segment `a → b` inside `r`, if any.
fn clip_segment(a: (f64, f64), b: (f64, f64), r: &Rect) -> Option<(f64, f64)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for (p, q) in [
        (-dx, a.0 - r.x0),
        (dx, r.x1 - a.0),
        (-dy, a.1 - r.y0),
        (dy, r.y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

fn lerp(a: (f64, f64), b: (f64, f64), t: f64) -> (f64, f64) {
    if t <= 0.0 {
        a
    } else if t >= 1.0 {
        b
    } else {
        (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
    }
}

/// The parts of a polyline inside `r`; a single-point run stays a single
/// point if it is inside.
pub(crate) fn clip_polyline(run: &[(f64, f64)], r: &Rect) -> Vec<Vec<(f64, f64)>> {
    if let [p] = run {
        return if r.contains(*p) {
            vec![vec![*p]]
        } else {
            Vec::new()
        };
    }
    let mut out = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for w in run.windows(2) {
        let (a, b) = (w[0], w[1]);
        match clip_segment(a, b, r) {
            None => {
                if !current.is_empty() {
                    out.push(std::mem::take(&mut current));
                }
            }
            Some((t0, t1)) => {
                if t0 > 0.0 && !current.is_empty() {
                    out.push(std::mem::take(&mut current));
                }
                if current.is_empty() {
                    current.push(lerp(a, b, t0));
                }
                current.push(lerp(a, b, t1));
                if t1 < 1.0 {
                    out.push(std::mem::take(&mut current));
                }
            }
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// Drops consecutive points that land on the same pixel (`to_pixel` is
/// the exact map plotters will apply), keeping the last of the run so the
/// polyline still ends where the data ends.
pub(crate) fn dedup_pixels(
    run: Vec<(f64, f64)>,
    to_pixel: impl Fn((f64, f64)) -> (i32, i32),
) -> Vec<(f64, f64)> {
    let mut out: Vec<((i32, i32), (f64, f64))> = Vec::with_capacity(run.len());
    for p in run {
        let px = to_pixel(p);
        let n = out.len();
        match out.last_mut() {
            // Same pixel: keep the first point of the polyline, otherwise the
            // latest one.
            Some((last, kept)) if *last == px => {
                if n > 1 {
                    *kept = p;
                }
            }
            _ => out.push((px, p)),
        }
    }
    out.into_iter().map(|(_, p)| p).collect()
}

/// Drops markers that land on a pixel an earlier marker already covers.
pub(crate) fn dedup_markers(
    points: Vec<(f64, f64)>,
    to_pixel: impl Fn((f64, f64)) -> (i32, i32),
) -> Vec<(f64, f64)> {
    let mut seen = HashSet::new();
    points
        .into_iter()
        .filter(|p| seen.insert(to_pixel(*p)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNIT: Rect = Rect {
        x0: 0.0,
        x1: 1.0,
        y0: 0.0,
        y1: 1.0,
    };

    #[test]
    fn decimation_keeps_extremes_and_ends() {
        let slots: Vec<Slot> = (0..10_000)
            .map(|i| {
                let x = f64::from(i);
                Some((x, if i == 4321 { 100.0 } else { (x * 0.01).sin() }))
            })
            .collect();
        let d = decimate(&slots, 400);
        assert!(d.len() <= 402, "{}", d.len());
        assert_eq!(d.first(), slots.first());
        assert_eq!(d.last(), slots.last());
        assert!(d.contains(&Some((4321.0, 100.0))));
        assert_eq!(bounds(&d, |p| p.1), bounds(&slots, |p| p.1));
    }

    #[test]
    fn decimation_keeps_gaps() {
        let mut slots: Vec<Slot> = (0..5000).map(|i| Some((f64::from(i), 0.0))).collect();
        slots[2500] = None;
        let d = decimate(&slots, 100);
        assert!(d.contains(&None));
        assert_eq!(runs(&d).len(), 2);
    }

    #[test]
    fn short_series_are_untouched() {
        let slots: Vec<Slot> = vec![Some((0.0, 1.0)), None, Some((2.0, 3.0))];
        assert_eq!(decimate(&slots, 4000), slots);
    }

    #[test]
    fn markers_are_thinned_by_stride() {
        let slots: Vec<Slot> = (0..1000).map(|i| Some((f64::from(i), 0.0))).collect();
        let m = thin_markers(&slots, 100);
        assert_eq!(m.len(), 100);
        assert_eq!(m[1], (10.0, 0.0));
    }

    #[test]
    fn runs_split_at_gaps() {
        let slots = vec![
            Some((0.0, 0.0)),
            None,
            None,
            Some((1.0, 1.0)),
            Some((2.0, 2.0)),
        ];
        assert_eq!(
            runs(&slots),
            vec![vec![(0.0, 0.0)], vec![(1.0, 1.0), (2.0, 2.0)]]
        );
    }

    #[test]
    fn clipping_cuts_at_the_border() {
        let parts = clip_polyline(&[(-0.5, 0.5), (0.5, 0.5), (1.5, 0.5), (0.5, 0.0)], &UNIT);
        assert_eq!(
            parts,
            vec![
                vec![(0.0, 0.5), (0.5, 0.5), (1.0, 0.5)],
                vec![(1.0, 0.25), (0.5, 0.0)]
            ]
        );
        assert!(clip_polyline(&[(2.0, 2.0), (3.0, 3.0)], &UNIT).is_empty());
        assert!(clip_polyline(&[(2.0, 2.0)], &UNIT).is_empty());
        assert_eq!(clip_polyline(&[(0.5, 0.5)], &UNIT), vec![vec![(0.5, 0.5)]]);
    }

    #[test]
    fn pixel_dedup_keeps_first_and_last() {
        let px = |(x, y): (f64, f64)| (x.floor() as i32, y.floor() as i32);
        let run = vec![(0.1, 0.0), (0.2, 0.0), (0.3, 0.0), (1.5, 0.0), (1.6, 0.0)];
        assert_eq!(dedup_pixels(run, px), vec![(0.1, 0.0), (1.6, 0.0)]);
        let m = dedup_markers(vec![(0.1, 0.0), (1.5, 0.0), (0.2, 0.0)], px);
        assert_eq!(m, vec![(0.1, 0.0), (1.5, 0.0)]);
    }
}
