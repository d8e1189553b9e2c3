//! Axis ranges, tick positions and tick labels.
//!
//! Everything here works in *axis space*: the data value for a linear axis,
//! `log10(value)` for a logarithmic one. The plotters coordinate type
//! [`AxisSpec`] maps axis space linearly to pixels and hands plotters the
//! tick positions computed here, so the mesh, the labels and our own layout
//! (label widths) always agree.

use std::ops::Range;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};

use crate::PlotError;

/// Relative margin added on each side of an automatic range.
const MARGIN: f64 = 0.05;

/// Linear or base-10 logarithmic axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scale {
    Linear,
    Log10,
}

impl Scale {
    /// Data value to axis space; `None` for values the axis cannot show.
    pub(crate) fn forward(self, v: f64) -> Option<f64> {
        match self {
            Self::Linear => v.is_finite().then_some(v),
            Self::Log10 => (v.is_finite() && v > 0.0).then(|| v.log10()),
        }
    }
}

/// The automatic range of axis-space data bounds `(lo, hi)`: widened by
/// [`MARGIN`] on each side; a constant (or numerically constant) range is
/// centred on its value; no data gives `[0, 1]`.
pub(crate) fn auto_range(bounds: Option<(f64, f64)>, scale: Scale) -> (f64, f64) {
    let Some((lo, hi)) = bounds else {
        return (0.0, 1.0);
    };
    let magnitude = lo.abs().max(hi.abs());
    // A span below 1e-9 of the magnitude has no resolvable ticks in f64.
    if hi - lo <= magnitude * 1e-9 || magnitude < 1e-290 {
        let centre = 0.5 * lo + 0.5 * hi;
        let pad = match scale {
            Scale::Log10 => 0.5, // half a decade each side
            Scale::Linear if centre.abs() >= 1e-290 => 0.1 * centre.abs(),
            Scale::Linear => 1.0,
        };
        return (centre - pad, centre + pad);
    }
    // Written as differences of scaled values so that a span near f64::MAX
    // does not overflow.
    let pad = MARGIN * hi - MARGIN * lo;
    let (a, b) = (lo - pad, hi + pad);
    if a.is_finite() && b.is_finite() {
        (a, b)
    } else {
        (lo, hi)
    }
}

/// Checks a user-supplied range and converts it to axis space.
pub(crate) fn user_range(
    axis: &'static str,
    (lo, hi): (f64, f64),
    scale: Scale,
) -> Result<(f64, f64), PlotError> {
    let err = |reason| PlotError::InvalidRange {
        axis,
        lo,
        hi,
        reason,
    };
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(err("both ends must be finite"));
    }
    if lo >= hi {
        return Err(err("lower end must be below upper end"));
    }
    match scale {
        Scale::Linear => Ok((lo, hi)),
        Scale::Log10 if lo > 0.0 => Ok((lo.log10(), hi.log10())),
        Scale::Log10 => Err(err("a logarithmic axis needs positive ends")),
    }
}

/// Widens `(lo, hi)` around its centre to span `span`.
pub(crate) fn widen(lo: f64, hi: f64, span: f64) -> (f64, f64) {
    let centre = 0.5 * lo + 0.5 * hi;
    (centre - 0.5 * span, centre + 0.5 * span)
}

/// Major ticks with their labels plus minor (grid-only) ticks, in axis space.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Ticks {
    pub(crate) major: Vec<f64>,
    pub(crate) labels: Vec<String>,
    pub(crate) minor: Vec<f64>,
}

/// Upper bound on ticks per axis, whatever the request.
const MAX_TICKS: usize = 100;

/// The smallest of 1, 2, 5 × 10^k that is ≥ `raw`, as (step, mantissa, k).
fn nice_step(raw: f64) -> Option<(f64, u8, i32)> {
    if !(raw.is_finite() && raw > 0.0) {
        return None;
    }
    let k = raw.log10().floor() as i32;
    for k in [k, k + 1] {
        let mag = 10f64.powi(k);
        for m in [1u8, 2, 5] {
            let step = f64::from(m) * mag;
            if step >= raw * (1.0 - 1e-12) {
                return Some((step, m, k));
            }
        }
    }
    None
}

/// Integer multiples of `step` inside `[lo, hi]`.
fn multiples(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil();
    let last = (hi / step + 1e-9).floor();
    if !(first.is_finite() && last.is_finite()) || last < first || last - first > 10_000.0 {
        return Vec::new();
    }
    // Counting from `first` avoids accumulating rounding errors.
    (0..=(last - first) as u64)
        .map(|i| (first + i as f64) * step)
        .filter(|v| *v >= lo - 1e-9 * step && *v <= hi + 1e-9 * step)
        .map(|v| v.clamp(lo, hi))
        .collect()
}

/// "Nice" linear ticks: at most about `max_count` major ticks at multiples
/// of 1, 2 or 5 × 10^k, minor ticks subdividing them.
pub(crate) fn linear_ticks(lo: f64, hi: f64, max_count: usize) -> Ticks {
    let max_count = max_count.clamp(2, MAX_TICKS);
    let Some((step, mantissa, k)) = nice_step((hi - lo) / max_count as f64) else {
        return Ticks::default();
    };
    let major = multiples(lo, hi, step);
    let sub = match mantissa {
        2 => 4.0,
        _ => 5.0,
    };
    let minor = multiples(lo, hi, step / sub)
        .into_iter()
        .filter(|v| {
            let r = v / step;
            (r - r.round()).abs() > 1e-6
        })
        .collect();
    let labels = linear_labels(&major, step, k);
    Ticks {
        major,
        labels,
        minor,
    }
}

/// Labels for ticks spaced `step = m × 10^k`: fixed notation with just
/// enough decimals, scientific notation for very large or small magnitudes.
fn linear_labels(ticks: &[f64], step: f64, k: i32) -> Vec<String> {
    let magnitude = ticks.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let e = if magnitude > 0.0 {
        magnitude.log10().floor() as i32
    } else {
        0
    };
    let scientific = magnitude > 0.0 && (e >= 5 || e <= -4);
    ticks
        .iter()
        .map(|&v| {
            // Rounding noise around zero (and -0.0) prints as zero.
            let v = if v.abs() < 1e-9 * step { 0.0 } else { v };
            if scientific && v == 0.0 {
                "0".to_owned()
            } else if scientific {
                let digits = usize::try_from(e - k).unwrap_or(0);
                format!("{v:.digits$e}")
            } else {
                let decimals = usize::try_from(-k).unwrap_or(0);
                format!("{v:.decimals$}")
            }
        })
        .collect()
}

/// `10` followed by `k` in Unicode superscript digits (`10⁻³`).
fn power_of_ten(k: i64) -> String {
    let mut s = String::from("10");
    for c in k.to_string().chars() {
        s.push(match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        });
    }
    s
}

/// Ticks of a logarithmic axis spanning `[lo, hi]` in log10 space: decades
/// labelled `10ᵏ` (every n-th decade if there are many), minor grid lines at
/// 2…9 × 10ᵏ (or at the skipped decades). Less than two decades in range
/// falls back to linear ticks of the values themselves.
pub(crate) fn log_ticks(lo: f64, hi: f64, max_count: usize) -> Ticks {
    let max_count = max_count.clamp(2, MAX_TICKS);
    let first = (lo - 1e-9).ceil();
    let last = (hi + 1e-9).floor();
    if !(first.is_finite() && last.is_finite()) {
        return Ticks::default();
    }
    if last - first < 1.0 {
        let (vlo, vhi) = (10f64.powf(lo), 10f64.powf(hi));
        if !(vlo.is_finite() && vhi.is_finite() && vlo > 0.0) {
            return Ticks::default();
        }
        let lin = linear_ticks(vlo, vhi, max_count.min(6));
        let (major, labels) = lin
            .major
            .iter()
            .zip(lin.labels)
            .filter(|(v, _)| **v > 0.0)
            .map(|(v, l)| (v.log10().clamp(lo, hi), l))
            .unzip();
        return Ticks {
            major,
            labels,
            minor: Vec::new(),
        };
    }
    let (first, last) = (first as i64, last as i64);
    let decades = (last - first + 1) as usize;
    let stride = decades.div_ceil(max_count).max(1) as i64;
    let mut major = Vec::new();
    let mut labels = Vec::new();
    let mut minor = Vec::new();
    for d in first..=last {
        if d.rem_euclid(stride) == 0 {
            major.push(d as f64);
            labels.push(power_of_ten(d));
        } else {
            minor.push(d as f64);
        }
    }
    // 2…9 × 10ᵏ only while a decade is tall enough to show eight lines.
    if stride == 1 && decades <= 8 {
        for d in (first - 1)..=last {
            for m in 2..=9 {
                let v = d as f64 + f64::from(m).log10();
                if v >= lo && v <= hi {
                    minor.push(v);
                }
            }
        }
    }
    Ticks {
        major,
        labels,
        minor,
    }
}

/// Ticks for `scale` over `[lo, hi]` (axis space).
pub(crate) fn ticks(scale: Scale, lo: f64, hi: f64, max_count: usize) -> Ticks {
    match scale {
        Scale::Linear => linear_ticks(lo, hi, max_count),
        Scale::Log10 => log_ticks(lo, hi, max_count),
    }
}

/// A plotters coordinate: linear map of axis space onto pixels, with the
/// key points (grid lines) given by [`Ticks`].
#[derive(Debug, Clone)]
pub(crate) struct AxisSpec {
    pub(crate) lo: f64,
    pub(crate) hi: f64,
    pub(crate) ticks: Ticks,
}

impl AxisSpec {
    /// The label of the major tick at `v` (empty if `v` is not one).
    pub(crate) fn label(&self, v: f64) -> String {
        self.ticks
            .major
            .iter()
            .position(|m| m.to_bits() == v.to_bits())
            .and_then(|i| self.ticks.labels.get(i))
            .cloned()
            .unwrap_or_default()
    }
}

/// The mapping of plotters' `RangedCoordf64`, so that pixel positions we
/// compute ourselves (for de-duplication) equal the ones plotters draws.
pub(crate) fn map_linear(lo: f64, hi: f64, v: f64, limit: (i32, i32)) -> i32 {
    let span = hi - lo;
    if span == 0.0 || !span.is_finite() {
        return limit.0 + (limit.1 - limit.0) / 2;
    }
    let logic = (v - lo) / span;
    let actual = f64::from(limit.1 - limit.0);
    if !logic.is_finite() {
        return if logic > 0.0 { limit.1 } else { limit.0 };
    }
    // `as` saturates, so points far outside stay representable.
    if actual >= 0.0 {
        limit
            .0
            .saturating_add((actual * logic + 1e-3).floor() as i32)
    } else {
        limit
            .0
            .saturating_add((actual * logic - 1e-3).ceil() as i32)
    }
}

impl Ranged for AxisSpec {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        map_linear(self.lo, self.hi, *value, limit)
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.ticks.minor.clone()
        } else {
            self.ticks.major.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_range_adds_margin() {
        let (a, b) = auto_range(Some((0.0, 10.0)), Scale::Linear);
        assert!((a + 0.5).abs() < 1e-12 && (b - 10.5).abs() < 1e-12);
    }

    #[test]
    fn constant_and_empty_ranges_are_widened() {
        assert_eq!(auto_range(None, Scale::Linear), (0.0, 1.0));
        assert_eq!(auto_range(Some((0.0, 0.0)), Scale::Linear), (-1.0, 1.0));
        let (a, b) = auto_range(Some((5.0, 5.0)), Scale::Linear);
        assert!(a < 5.0 && b > 5.0);
        assert_eq!(auto_range(Some((-3.0, -3.0)), Scale::Log10), (-3.5, -2.5));
    }

    #[test]
    fn huge_ranges_do_not_overflow() {
        let (a, b) = auto_range(Some((-f64::MAX, f64::MAX)), Scale::Linear);
        assert!(a.is_finite() && b.is_finite());
    }

    #[test]
    fn user_ranges_are_validated() {
        assert!(user_range("x", (1.0, 0.0), Scale::Linear).is_err());
        assert!(user_range("x", (f64::NAN, 1.0), Scale::Linear).is_err());
        assert!(user_range("y", (0.0, 1.0), Scale::Log10).is_err());
        assert_eq!(
            user_range("y", (1e-3, 1e2), Scale::Log10).ok(),
            Some((-3.0, 2.0))
        );
    }

    #[test]
    fn linear_ticks_are_nice_multiples() {
        let t = linear_ticks(-0.3, 10.4, 6);
        assert_eq!(t.major, vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(t.labels, vec!["0", "2", "4", "6", "8", "10"]);
        assert!(t.minor.contains(&1.0) && !t.minor.contains(&2.0));
    }

    #[test]
    fn linear_labels_use_decimals_or_scientific_notation() {
        let t = linear_ticks(0.0, 0.5, 5);
        assert_eq!(t.labels, vec!["0.0", "0.1", "0.2", "0.3", "0.4", "0.5"]);
        let t = linear_ticks(0.0, 3e-5, 3);
        assert_eq!(t.labels, vec!["0", "1e-5", "2e-5", "3e-5"]);
        let t = linear_ticks(1e6, 2e6, 2);
        assert_eq!(t.labels, vec!["1.0e6", "1.5e6", "2.0e6"]);
        let t = linear_ticks(-1.0, 1.0, 4);
        assert_eq!(t.labels, vec!["-1.0", "-0.5", "0.0", "0.5", "1.0"]);
    }

    #[test]
    fn log_ticks_label_decades() {
        let t = log_ticks(-6.2, 0.3, 10);
        assert_eq!(t.major, vec![-6.0, -5.0, -4.0, -3.0, -2.0, -1.0, 0.0]);
        assert_eq!(t.labels[0], "10⁻⁶");
        assert_eq!(t.labels[6], "10⁰");
        assert!(t.minor.iter().all(|v| *v >= -6.2 && *v <= 0.3));
        assert!(!t.minor.is_empty());
    }

    #[test]
    fn many_decades_are_strided() {
        let t = log_ticks(-30.0, 2.0, 8);
        assert!(t.major.len() <= 9);
        assert!(t.major.iter().all(|d| (*d as i64).rem_euclid(5) == 0));
    }

    #[test]
    fn narrow_log_range_falls_back_to_linear_labels() {
        let t = log_ticks(2f64.log10(), 8f64.log10(), 6);
        assert!(t.labels.contains(&"4".to_owned()));
        assert!(t.major.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn superscripts() {
        assert_eq!(power_of_ten(-12), "10⁻¹²");
        assert_eq!(power_of_ten(3), "10³");
    }

    #[test]
    fn map_matches_plotters() {
        use plotters::coord::types::RangedCoordf64;
        let ours = AxisSpec {
            lo: -1.5,
            hi: 7.25,
            ticks: Ticks::default(),
        };
        let theirs: RangedCoordf64 = (-1.5..7.25).into();
        for i in 0..=100 {
            let v = -2.0 + f64::from(i) * 0.1;
            for limit in [(10, 590), (390, 12)] {
                assert_eq!(ours.map(&v, limit), theirs.map(&v, limit), "v = {v}");
            }
        }
    }
}
