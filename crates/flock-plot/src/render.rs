//! Layout and drawing with plotters' SVG backend.

use std::path::Path;

use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::axis::{self, AxisSpec, Scale, Ticks};
use crate::prep::{self, Rect, Slot};
use crate::{Figure, PALETTE, PlotError, SeriesColor, SeriesStyle};

/// plotters' SVG backend writes `font-size = size / 1.24`; we think in SVG
/// pixels and pre-multiply.
const SVG_FONT_SCALE: f64 = 1.24;
/// Font sizes in SVG pixels.
const TITLE_PX: f64 = 16.0;
const DESC_PX: f64 = 14.0;
const TICK_PX: f64 = 12.0;
const LEGEND_PX: f64 = 12.0;
/// Generic padding in pixels.
const PAD: i32 = 10;
/// Outward tick marks; plotters puts labels at twice this distance.
const TICK_LEN: i32 = 5;
/// Length of the line sample in a legend row.
const SAMPLE_W: i32 = 28;
/// Supported figure sizes in pixels.
const MIN_SIZE: (u32, u32) = (200, 150);
const MAX_SIZE: u32 = 16_384;
/// Smallest plotting area the layout accepts, in pixels.
const MIN_PLOT: i32 = 40;
/// Dash and gap length of dashed lines, in pixels.
const DASH: (i32, i32) = (8, 5);

/// Estimated width of `text` at `px` font size. The SVG backend cannot
/// measure text (there is no font here, see the crate docs), so layout uses
/// an average advance of 0.6 em per character, a slight over-estimate for
/// sans-serif digits and lower-case letters.
fn text_width(text: &str, px: f64) -> f64 {
    text.chars().count() as f64 * 0.6 * px
}

fn font(px: f64) -> FontDesc<'static> {
    FontDesc::new(
        FontFamily::SansSerif,
        px * SVG_FONT_SCALE,
        FontStyle::Normal,
    )
}

fn to_i32(v: f64) -> i32 {
    // Only used on layout sizes that are bounded by MAX_SIZE.
    v.ceil().clamp(0.0, f64::from(MAX_SIZE)) as i32
}

/// A series reduced to what will be drawn, in axis space.
struct Drawable {
    label: String,
    style: SeriesStyle,
    color: RGBColor,
    /// Polylines with at least two points (line styles).
    lines: Vec<Vec<(f64, f64)>>,
    /// Markers, or isolated points of a line series.
    dots: Vec<(f64, f64)>,
}

/// Pixel geometry and axes of the chart.
struct Layout {
    width: i32,
    height: i32,
    title_h: i32,
    legend_w: i32,
    margin: (i32, i32, i32, i32), // top, right, bottom, left
    xlab_h: i32,
    ylab_w: i32,
    plot_w: i32,
    plot_h: i32,
    x: AxisSpec,
    y: AxisSpec,
}

impl Layout {
    fn chart_w(&self) -> i32 {
        self.width - self.legend_w
    }

    fn chart_h(&self) -> i32 {
        self.height - self.title_h
    }

    fn view(&self) -> Rect {
        Rect {
            x0: self.x.lo,
            x1: self.x.hi,
            y0: self.y.lo,
            y1: self.y.hi,
        }
    }

    /// The pixel plotters will draw an axis-space point at (relative to the
    /// plotting area; only equality matters).
    fn to_pixel(&self, (x, y): (f64, f64)) -> (i32, i32) {
        (
            axis::map_linear(self.x.lo, self.x.hi, x, (0, self.plot_w - 1)),
            axis::map_linear(self.y.lo, self.y.hi, y, (self.plot_h - 1, 0)),
        )
    }
}

fn resolve_color(color: SeriesColor, auto: &mut usize) -> RGBColor {
    let pick = |i: usize| {
        let (r, g, b) = PALETTE[i % PALETTE.len()];
        RGBColor(r, g, b)
    };
    match color {
        SeriesColor::Auto => {
            *auto += 1;
            pick(*auto - 1)
        }
        SeriesColor::Palette(i) => pick(i),
        SeriesColor::Rgb(r, g, b) => RGBColor(r, g, b),
    }
}

fn max_label_width(ticks: &Ticks, px: f64) -> f64 {
    ticks
        .labels
        .iter()
        .map(|l| text_width(l, px))
        .fold(0.0, f64::max)
}

/// Widens one range so both axes have the same units per pixel.
fn equalize(x: (f64, f64), y: (f64, f64), (px_w, px_h): (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let ux = (x.1 - x.0) / px_w;
    let uy = (y.1 - y.0) / px_h;
    if !(ux.is_finite() && uy.is_finite() && ux > 0.0 && uy > 0.0) {
        return (x, y);
    }
    if ux > uy {
        (x, axis::widen(y.0, y.1, ux * px_h))
    } else {
        (axis::widen(x.0, x.1, uy * px_w), y)
    }
}

/// Places title, legend, label areas and plotting area, and fixes the axes.
///
/// Label widths depend on the tick labels, which depend on the ranges,
/// which (with equal aspect) depend on the plotting area left over by the
/// labels; a few rounds of growing the label areas settle this.
fn layout(
    fig: &Figure,
    scale_y: Scale,
    ranges: ((f64, f64), (f64, f64)),
    legend_labels: &[&str],
) -> Result<Layout, PlotError> {
    let (w, h) = fig.size;
    let size_err = |reason| PlotError::InvalidSize {
        width: w,
        height: h,
        reason,
    };
    if w < MIN_SIZE.0 || h < MIN_SIZE.1 {
        return Err(size_err("smaller than 200x150"));
    }
    if w > MAX_SIZE || h > MAX_SIZE {
        return Err(size_err("larger than 16384x16384"));
    }
    let (width, height) = (to_i32(f64::from(w)), to_i32(f64::from(h)));
    let title_h = if fig.title.is_empty() {
        PAD
    } else {
        to_i32(TITLE_PX * 2.2)
    };
    let legend_w = if legend_labels.is_empty() {
        0
    } else {
        let text = legend_labels
            .iter()
            .map(|l| text_width(l, LEGEND_PX))
            .fold(0.0, f64::max);
        let want = f64::from(PAD + SAMPLE_W + 6 + PAD) + text;
        to_i32(want.min(0.3 * f64::from(width)))
    };
    let desc_x = if fig.x_label.is_empty() {
        0
    } else {
        to_i32(DESC_PX * 1.3)
    };
    let desc_y = if fig.y_label.is_empty() {
        0
    } else {
        to_i32(DESC_PX * 1.3) + 4
    };
    let xlab_h = 2 * TICK_LEN + to_i32(TICK_PX * 1.3) + 4 + desc_x;
    let (top, bottom, left) = (6, PAD, PAD);
    let mut right = 2 * PAD;
    let mut ylab_w = 2 * TICK_LEN + desc_y + to_i32(text_width("0.0", TICK_PX)) + 4;
    let equal = fig.equal_aspect && scale_y == Scale::Linear;
    let mut round = 0;
    loop {
        let plot_w = width - legend_w - left - right - ylab_w;
        let plot_h = height - title_h - top - bottom - xlab_h;
        if plot_w < MIN_PLOT || plot_h < MIN_PLOT {
            return Err(size_err("no room left for the plotting area"));
        }
        let (xr, yr) = if equal {
            equalize(
                ranges.0,
                ranges.1,
                (f64::from(plot_w - 1), f64::from(plot_h - 1)),
            )
        } else {
            ranges
        };
        let xt = axis::ticks(Scale::Linear, xr.0, xr.1, (plot_w / 75) as usize);
        let yt = axis::ticks(scale_y, yr.0, yr.1, (plot_h / 40) as usize);
        let need_y = 2 * TICK_LEN + desc_y + to_i32(max_label_width(&yt, TICK_PX)) + 4;
        let need_r = xt
            .labels
            .last()
            .map_or(0, |l| to_i32(0.5 * text_width(l, TICK_PX)) + 4)
            .max(2 * PAD);
        round += 1;
        if (need_y <= ylab_w && need_r <= right) || round == 5 {
            return Ok(Layout {
                width,
                height,
                title_h,
                legend_w,
                margin: (top, right, bottom, left),
                xlab_h,
                ylab_w,
                plot_w,
                plot_h,
                x: AxisSpec {
                    lo: xr.0,
                    hi: xr.1,
                    ticks: xt,
                },
                y: AxisSpec {
                    lo: yr.0,
                    hi: yr.1,
                    ticks: yt,
                },
            });
        }
        ylab_w = ylab_w.max(need_y);
        right = right.max(need_r);
    }
}

/// Reduces a series to its drawable parts inside the view.
fn reduce(slots: &[Slot], style: SeriesStyle, fig: &Figure, lay: &Layout) -> Drawable {
    let view = lay.view();
    let mut lines = Vec::new();
    let mut dots = Vec::new();
    match style {
        SeriesStyle::Markers => {
            let inside = prep::thin_markers(slots, fig.max_markers)
                .into_iter()
                .filter(|&(x, y)| x >= view.x0 && x <= view.x1 && y >= view.y0 && y <= view.y1)
                .collect();
            dots = prep::dedup_markers(inside, |p| lay.to_pixel(p));
        }
        SeriesStyle::Line | SeriesStyle::ThinLine | SeriesStyle::Dashed => {
            for run in prep::runs(&prep::decimate(slots, fig.max_points)) {
                for part in prep::clip_polyline(&run, &view) {
                    let part = prep::dedup_pixels(part, |p| lay.to_pixel(p));
                    match part.as_slice() {
                        [p] => dots.push(*p),
                        _ => lines.push(part),
                    }
                }
            }
        }
    }
    Drawable {
        label: String::new(),
        style,
        color: BLACK,
        lines,
        dots,
    }
}

/// Cuts `label` to at most `max_chars` characters, ending in `…` if cut.
fn truncate(label: &str, max_chars: usize) -> String {
    if label.chars().count() <= max_chars {
        label.to_owned()
    } else {
        let mut s: String = label.chars().take(max_chars.saturating_sub(1)).collect();
        s.push('…');
        s
    }
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

fn draw_legend(area: &Area<'_>, entries: &[&Drawable], lay: &Layout) -> Result<(), PlotError> {
    let row_h = to_i32(LEGEND_PX * 1.6);
    let max_rows = usize::try_from((lay.plot_h - 8) / row_h)
        .unwrap_or(0)
        .max(1);
    let (shown, hidden) = if entries.len() <= max_rows {
        (entries.len(), 0)
    } else {
        (max_rows - 1, entries.len() - (max_rows - 1))
    };
    let rows = i32::try_from(shown + usize::from(hidden > 0)).unwrap_or(i32::MAX);
    let text_x = PAD + SAMPLE_W + 6;
    let max_chars = (f64::from(lay.legend_w - text_x - 4) / (0.6 * LEGEND_PX)).floor();
    let max_chars = max_chars.max(1.0) as usize;
    let box_w = lay.legend_w - PAD / 2;
    area.draw(&Rectangle::new(
        [(PAD / 2, 0), (box_w, rows * row_h + 8)],
        RGBColor(0, 0, 0).mix(0.25).stroke_width(1),
    ))
    .map_err(PlotError::draw)?;
    let text_style = font(LEGEND_PX)
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (i, d) in entries.iter().take(shown).enumerate() {
        let y = 4 + row_h * i32::try_from(i).unwrap_or(0) + row_h / 2;
        let (x0, x1) = (PAD, PAD + SAMPLE_W);
        match d.style {
            SeriesStyle::Line | SeriesStyle::ThinLine => area
                .draw(&PathElement::new(
                    vec![(x0, y), (x1, y)],
                    d.color.stroke_width(line_width(d.style)),
                ))
                .map_err(PlotError::draw)?,
            SeriesStyle::Dashed => area
                .draw(&DashedPathElement::new(
                    vec![(x0, y), (x1, y)],
                    DASH.0,
                    DASH.1,
                    d.color.stroke_width(2),
                ))
                .map_err(PlotError::draw)?,
            SeriesStyle::Markers => area
                .draw(&Circle::new(((x0 + x1) / 2, y), 3, d.color.filled()))
                .map_err(PlotError::draw)?,
        }
        area.draw_text(&truncate(&d.label, max_chars), &text_style, (text_x, y))
            .map_err(PlotError::draw)?;
    }
    if hidden > 0 {
        let y = 4 + row_h * i32::try_from(shown).unwrap_or(0) + row_h / 2;
        let grey = RGBColor(0x55, 0x55, 0x55);
        area.draw_text(
            &format!("… {hidden} more"),
            &font(LEGEND_PX)
                .color(&grey)
                .pos(Pos::new(HPos::Left, VPos::Center)),
            (PAD, y),
        )
        .map_err(PlotError::draw)?;
    }
    Ok(())
}

fn line_width(style: SeriesStyle) -> u32 {
    match style {
        SeriesStyle::ThinLine => 1,
        _ => 2,
    }
}

fn draw(root: &Area<'_>, fig: &Figure, lay: &Layout, series: &[Drawable]) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(PlotError::draw)?;
    let (top, right, bottom, left) = lay.margin;
    if !fig.title.is_empty() {
        let centre = left + lay.ylab_w + lay.plot_w / 2;
        root.draw_text(
            &fig.title,
            &font(TITLE_PX)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center)),
            (centre, lay.title_h / 2 + 2),
        )
        .map_err(PlotError::draw)?;
    }
    let chart_area = root
        .clone()
        .shrink((0, lay.title_h), (lay.chart_w(), lay.chart_h()));
    let mut chart = ChartBuilder::on(&chart_area)
        .margin_top(top)
        .margin_right(right)
        .margin_bottom(bottom)
        .margin_left(left)
        .x_label_area_size(lay.xlab_h)
        .y_label_area_size(lay.ylab_w)
        .build_cartesian_2d(lay.x.clone(), lay.y.clone())
        .map_err(PlotError::draw)?;

    let (x_spec, y_spec) = (lay.x.clone(), lay.y.clone());
    let x_fmt = move |v: &f64| x_spec.label(*v);
    let y_fmt = move |v: &f64| y_spec.label(*v);
    let mut mesh = chart.configure_mesh();
    mesh.label_style(font(TICK_PX).color(&BLACK))
        .axis_desc_style(font(DESC_PX).color(&BLACK))
        .bold_line_style(RGBColor(0, 0, 0).mix(0.15).stroke_width(1))
        .light_line_style(RGBColor(0, 0, 0).mix(0.06).stroke_width(1))
        .axis_style(BLACK.stroke_width(1))
        .set_all_tick_mark_size(TICK_LEN)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt);
    if !fig.x_label.is_empty() {
        mesh.x_desc(fig.x_label.as_str());
    }
    if !fig.y_label.is_empty() {
        mesh.y_desc(fig.y_label.as_str());
    }
    mesh.draw().map_err(PlotError::draw)?;

    for d in series {
        let width = line_width(d.style);
        for line in &d.lines {
            let style = d.color.stroke_width(width);
            if d.style == SeriesStyle::Dashed {
                chart
                    .draw_series(DashedLineSeries::new(
                        line.iter().copied(),
                        DASH.0,
                        DASH.1,
                        style,
                    ))
                    .map_err(PlotError::draw)?;
            } else {
                chart
                    .draw_series(LineSeries::new(line.iter().copied(), style))
                    .map_err(PlotError::draw)?;
            }
        }
        let radius = match d.style {
            SeriesStyle::Markers => 2,
            _ => width,
        };
        chart
            .draw_series(
                d.dots
                    .iter()
                    .map(|p| Circle::new(*p, radius, d.color.filled())),
            )
            .map_err(PlotError::draw)?;
    }

    // Close the box: plotters draws only the left and bottom axis lines.
    let (x, y) = (&lay.x, &lay.y);
    chart
        .plotting_area()
        .draw(&PathElement::new(
            vec![(x.lo, y.hi), (x.hi, y.hi), (x.hi, y.lo)],
            BLACK.stroke_width(1),
        ))
        .map_err(PlotError::draw)?;

    if series
        .iter()
        .all(|d| d.lines.is_empty() && d.dots.is_empty())
    {
        chart
            .plotting_area()
            .draw(&Text::new(
                "no data",
                (0.5 * x.lo + 0.5 * x.hi, 0.5 * y.lo + 0.5 * y.hi),
                font(DESC_PX)
                    .color(&RGBColor(0x77, 0x77, 0x77))
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            ))
            .map_err(PlotError::draw)?;
    }

    let entries: Vec<&Drawable> = if fig.legend {
        series.iter().filter(|d| !d.label.is_empty()).collect()
    } else {
        Vec::new()
    };
    if !entries.is_empty() && lay.legend_w > 0 {
        let area = root.clone().shrink(
            (lay.chart_w(), lay.title_h + top),
            (lay.legend_w, lay.chart_h() - top),
        );
        draw_legend(&area, &entries, lay)?;
    }
    root.present().map_err(PlotError::draw)
}

/// Renders `fig` to an SVG document.
///
/// The output depends only on `fig`: no fonts, clocks or environment are
/// consulted, so equal figures give byte-identical strings.
///
/// # Errors
///
/// [`PlotError::InvalidRange`] for a bad fixed axis range,
/// [`PlotError::InvalidSize`] if the size leaves no room for the plot,
/// [`PlotError::Draw`] if plotters fails.
pub fn render_svg(fig: &Figure) -> Result<String, PlotError> {
    let scale_y = if fig.log_y {
        Scale::Log10
    } else {
        Scale::Linear
    };
    let slots: Vec<Vec<Slot>> = fig
        .series
        .iter()
        .map(|s| {
            s.points
                .iter()
                .map(|&(x, y)| Some((Scale::Linear.forward(x)?, scale_y.forward(y)?)))
                .collect()
        })
        .collect();
    let all = || slots.iter().flatten();
    let x_range = match fig.x_range {
        Some(r) => axis::user_range("x", r, Scale::Linear)?,
        None => axis::auto_range(prep::bounds(all(), |p| p.0), Scale::Linear),
    };
    let y_range = match fig.y_range {
        Some(r) => axis::user_range("y", r, scale_y)?,
        None => axis::auto_range(prep::bounds(all(), |p| p.1), scale_y),
    };
    let legend_labels: Vec<&str> = if fig.legend {
        fig.series
            .iter()
            .map(|s| s.label.as_str())
            .filter(|l| !l.is_empty())
            .collect()
    } else {
        Vec::new()
    };
    let lay = layout(fig, scale_y, (x_range, y_range), &legend_labels)?;

    let mut auto = 0;
    let drawables: Vec<Drawable> = fig
        .series
        .iter()
        .zip(&slots)
        .map(|(s, sl)| Drawable {
            label: s.label.clone(),
            color: resolve_color(s.color, &mut auto),
            ..reduce(sl, s.style, fig, &lay)
        })
        .collect();

    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(
            &mut buf,
            (
                u32::try_from(lay.width).unwrap_or(MIN_SIZE.0),
                u32::try_from(lay.height).unwrap_or(MIN_SIZE.1),
            ),
        )
        .into_drawing_area();
        draw(&root, fig, &lay, &drawables)?;
    }
    Ok(buf)
}

/// Renders `fig` and writes it to `path` (the parent directory must exist).
///
/// # Errors
///
/// [`PlotError::Render`] wrapping any [`render_svg`] error, or
/// [`PlotError::Write`] if the file cannot be written; both name `path`.
pub fn write_svg(fig: &Figure, path: &Path) -> Result<(), PlotError> {
    let svg = render_svg(fig).map_err(|reason| PlotError::Render {
        path: path.to_path_buf(),
        reason: Box::new(reason),
    })?;
    std::fs::write(path, svg).map_err(|source| PlotError::Write {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Series;

    /// Our predicted plotting area equals the one plotters builds, so the
    /// pixel de-duplication and equal aspect use the real geometry.
    #[test]
    fn layout_matches_plotters_plotting_area() {
        let fig = Figure::new("t")
            .x_label("x")
            .y_label("y")
            .series(Series::new("a", vec![(0.0, 0.0), (3.0, 1e4)]));
        let lay = layout(&fig, Scale::Linear, ((0.0, 3.0), (0.0, 1e4)), &["a"]).unwrap();
        let mut buf = String::new();
        let root = SVGBackend::with_string(&mut buf, (800, 500)).into_drawing_area();
        let area = root
            .clone()
            .shrink((0, lay.title_h), (lay.chart_w(), lay.chart_h()));
        let (top, right, bottom, left) = lay.margin;
        let chart = ChartBuilder::on(&area)
            .margin_top(top)
            .margin_right(right)
            .margin_bottom(bottom)
            .margin_left(left)
            .x_label_area_size(lay.xlab_h)
            .y_label_area_size(lay.ylab_w)
            .build_cartesian_2d(lay.x.clone(), lay.y.clone())
            .unwrap();
        let (w, h) = chart.plotting_area().dim_in_pixel();
        assert_eq!((w as i32, h as i32), (lay.plot_w, lay.plot_h));
        let (x0, y0) = chart.plotting_area().get_base_pixel();
        let corner = chart.backend_coord(&(lay.x.hi, lay.y.lo));
        let (px, py) = lay.to_pixel((lay.x.hi, lay.y.lo));
        assert_eq!(corner, (x0 + px, y0 + py));
    }

    #[test]
    fn equal_aspect_gives_equal_units_per_pixel() {
        let fig = Figure::new("").equal_aspect(true);
        let lay = layout(&fig, Scale::Linear, ((0.0, 10.0), (0.0, 1.0)), &[]).unwrap();
        let ux = (lay.x.hi - lay.x.lo) / f64::from(lay.plot_w - 1);
        let uy = (lay.y.hi - lay.y.lo) / f64::from(lay.plot_h - 1);
        assert!((ux / uy - 1.0).abs() < 1e-12, "{ux} vs {uy}");
        assert_eq!((lay.x.lo, lay.x.hi), (0.0, 10.0));
    }

    #[test]
    fn truncation_marks_cut_labels() {
        assert_eq!(truncate("agent 12", 20), "agent 12");
        assert_eq!(truncate("abcdef", 4), "abc…");
    }
}
