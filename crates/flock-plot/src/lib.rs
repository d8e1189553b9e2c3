//! Deterministic SVG figures of flock runs (plotters, SVG backend only).
//!
//! A small data-oriented plotting layer: a [`Figure`] holds [`Series`] of
//! `(x, y)` points and is rendered with [`render_svg`] or written with
//! [`write_svg`]. It knows nothing about vehicles or simulation; the caller
//! decides what the points mean.
//!
//! **Architecture invariant:** flock-plot depends on plotters and thiserror
//! only, and its output depends only on the [`Figure`] value.
//!
//! # Example
//!
//! ```
//! use flock_plot::{agent_series, agent_tracking, write_svg, Figure, SeriesStyle};
//!
//! # fn main() -> Result<(), flock_plot::PlotError> {
//! let t: Vec<f64> = (0..500).map(|k| 0.02 * f64::from(k)).collect();
//! let errors = (1..=3).map(|i| {
//!     let i = f64::from(i);
//!     t.iter().map(|&t| (t, i * (-t).exp())).collect()
//! });
//! let fig = Figure::new("Position error")
//!     .x_label("t [s]")
//!     .y_label("|p − p_d| [m]")
//!     .log_y(true)
//!     .extend(agent_series(errors, SeriesStyle::Line));
//! let dir = std::env::temp_dir();
//! write_svg(&fig, &dir.join("flock_plot_doc_error.svg"))?;
//!
//! // Top view: actual trajectory (thin) against the desired path (dashed).
//! let circle = |r: f64| (0..=200).map(|k| {
//!     let a = std::f64::consts::TAU * f64::from(k) / 200.0;
//!     (r * a.cos(), r * a.sin())
//! }).collect::<Vec<_>>();
//! let fig = Figure::new("Trajectories")
//!     .x_label("x [m]")
//!     .y_label("y [m]")
//!     .equal_aspect(true)
//!     .extend(agent_tracking([(circle(1.05), circle(1.0)), (circle(2.1), circle(2.0))]));
//! write_svg(&fig, &dir.join("flock_plot_doc_top.svg"))?;
//! # Ok(())
//! # }
//! ```
//!
//! # Text and fonts
//!
//! plotters is used with `default-features = false` and the features
//! `svg_backend`, `line_series`, `point_series`: neither `ttf` (font-kit,
//! system fonts) nor `ab_glyph` (a font file registered at run time) is
//! enabled. plotters then falls back to its built-in "naive" font, which
//! loads nothing and only *estimates* text extents, and the SVG backend
//! writes every label as an SVG `<text>` element with
//! `font-family="sans-serif"`: the viewer picks and shapes the glyphs. No
//! font is read, bundled or embedded, and no C library is involved. Because
//! text cannot be measured, the layout here estimates widths as 0.6 em per
//! character ([`render_svg`] leaves room accordingly); exact glyph positions
//! therefore vary slightly between SVG viewers, the SVG bytes do not.
//!
//! # Determinism
//!
//! Output is a pure function of the [`Figure`]: all coordinates are integer
//! pixels (plotters rounds), tick positions and labels are computed here
//! from the ranges, and nothing iterates a hash map into the output. Equal
//! figures therefore give byte-identical SVG, so committed reference
//! figures only change when data or this crate change.
//!
//! # Axes
//!
//! * **Automatic ranges** span all shown points of all series, widened by
//!   5 % of the span on each side. A constant coordinate `c` gets
//!   `c ± 0.1|c|` (`±1` for `c = 0`; half a decade each side on a log
//!   axis); a figure without shown points gets `[0, 1]` and a "no data"
//!   note. Fixed ranges ([`Figure::x_range`]) are used as given and must be
//!   finite and increasing (positive on a log axis).
//! * **Shown points** are those with finite `x` and `y` (and `y > 0` on a
//!   log axis); the others are skipped and break the line.
//! * **Equal aspect** ([`Figure::equal_aspect`]) widens one range about its
//!   centre until `Δx / w_px = Δy / h_px`.
//! * **Logarithmic y** ([`Figure::log_y`]) plots `log10 y`; decades are
//!   labelled `10ᵏ` (every n-th one if there are many), minor grid lines
//!   sit at `m·10ᵏ`, `m = 2…9`. A range of less than two decades is labelled
//!   with plain numbers instead.
//! * **Ticks** on linear axes are multiples of `{1, 2, 5}·10ᵏ`, about one
//!   per 75 px (x) or 40 px (y), printed with just enough decimals or in
//!   scientific notation for magnitudes ≥ 10⁵ or < 10⁻³.
//!
//! # Large inputs
//!
//! Series can hold tens of thousands of points. Before drawing, a line
//! series longer than [`Figure::max_points`] (default 4000) is decimated:
//! its points are cut into `(max_points − 2)/4` buckets of consecutive
//! indices, and each bucket keeps its points of smallest and largest `x`
//! and `y` plus its first gap, in original order, together with the very
//! first and last point. This keeps the min/max envelope of a time series
//! and the extent of a trajectory, so neither the look nor the axis ranges
//! change. Marker series are thinned to every k-th point so at most
//! [`Figure::max_markers`] (default 400) remain. Finally lines are clipped
//! to the plotting area and consecutive points falling on the same pixel
//! are merged. All steps depend only on values and order.
//!
//! # Look
//!
//! White background, framed plotting area, light major and fainter minor
//! grid, outward ticks, 12 px tick labels, 14 px axis labels, 16 px title.
//! Colours come from [`PALETTE`] (Category10), one per agent. The legend
//! sits right of the plot so it never covers data; entries that do not fit
//! the height are summarised as "… n more".

mod axis;
mod error;
mod figure;
mod prep;
mod render;

pub use error::PlotError;
pub use figure::{
    Figure, KEY_GREY, PALETTE, Series, SeriesColor, SeriesStyle, agent_series, agent_tracking,
};
pub use render::{render_svg, write_svg};
