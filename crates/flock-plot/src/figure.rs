//! The data model: series, their style, and the figure that holds them.

/// The fixed categorical palette: the ten colours of Tableau's "Category10"
/// (matplotlib's default cycle). Series coloured [`SeriesColor::Auto`] or
/// [`SeriesColor::Palette`] cycle through it modulo its length.
pub const PALETTE: [(u8, u8, u8); 10] = [
    (0x1F, 0x77, 0xB4), // blue
    (0xFF, 0x7F, 0x0E), // orange
    (0x2C, 0xA0, 0x2C), // green
    (0xD6, 0x27, 0x28), // red
    (0x94, 0x67, 0xBD), // purple
    (0x8C, 0x56, 0x4B), // brown
    (0xE3, 0x77, 0xC2), // pink
    (0x7F, 0x7F, 0x7F), // grey
    (0xBC, 0xBD, 0x22), // olive
    (0x17, 0xBE, 0xCF), // cyan
];

/// Neutral grey used for legend-only style keys ("actual", "desired").
pub const KEY_GREY: SeriesColor = SeriesColor::Rgb(0x55, 0x55, 0x55);

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SeriesStyle {
    /// Solid line, 2 px wide.
    #[default]
    Line,
    /// Solid line, 1 px wide: measured trajectories drawn over desired paths.
    ThinLine,
    /// Dashed line, 2 px wide: desired or reference curves.
    Dashed,
    /// Filled circles without a connecting line.
    Markers,
}

/// The colour of a series.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SeriesColor {
    /// The next palette colour: the k-th `Auto` series of a figure (counting
    /// from 0) gets `PALETTE[k % 10]`.
    #[default]
    Auto,
    /// `PALETTE[i % 10]`; use this to give related series (an agent's actual
    /// and desired curve) the same colour.
    Palette(usize),
    /// An explicit colour.
    Rgb(u8, u8, u8),
}

/// One curve of a figure: a label, its points and how to draw them.
///
/// Points that are not finite (NaN, ±inf) — and, on a logarithmic y axis,
/// points with `y <= 0` — are skipped: a line is broken there instead of
/// being joined across the gap.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text; an empty label keeps the series out of the legend.
    pub label: String,
    /// The `(x, y)` points in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Line, dashes or markers.
    pub style: SeriesStyle,
    /// Colour of the series.
    pub color: SeriesColor,
}

impl Series {
    /// A solid line with an automatic palette colour.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            style: SeriesStyle::Line,
            color: SeriesColor::Auto,
        }
    }

    /// Sets the drawing style.
    #[must_use]
    pub fn style(mut self, style: SeriesStyle) -> Self {
        self.style = style;
        self
    }

    /// Sets the colour.
    #[must_use]
    pub fn color(mut self, color: SeriesColor) -> Self {
        self.color = color;
        self
    }

    /// A series without points that only adds a legend entry (a style key
    /// such as "desired: dashed").
    pub fn legend_key(label: impl Into<String>, style: SeriesStyle, color: SeriesColor) -> Self {
        Self::new(label, Vec::new()).style(style).color(color)
    }
}

/// One series per agent, labelled `agent 1`, `agent 2`, … and coloured
/// `PALETTE[0]`, `PALETTE[1]`, … in input order.
pub fn agent_series<I>(curves: I, style: SeriesStyle) -> Vec<Series>
where
    I: IntoIterator<Item = Vec<(f64, f64)>>,
{
    curves
        .into_iter()
        .enumerate()
        .map(|(i, points)| {
            Series::new(format!("agent {}", i + 1), points)
                .style(style)
                .color(SeriesColor::Palette(i))
        })
        .collect()
}

/// Actual trajectories against desired paths, one `(actual, desired)` pair
/// per agent.
///
/// Agent `i` (1-based) gets palette colour `i - 1` for both curves: the
/// desired path dashed and drawn first, the actual trajectory as a thin line
/// on top, labelled `agent i`. Two grey legend keys, `actual` and
/// `desired`, come first so the legend explains the line styles.
pub fn agent_tracking<I>(pairs: I) -> Vec<Series>
where
    I: IntoIterator<Item = (Vec<(f64, f64)>, Vec<(f64, f64)>)>,
{
    let (actual, desired): (Vec<_>, Vec<_>) = pairs.into_iter().unzip();
    let mut out = Vec::with_capacity(2 * actual.len() + 2);
    out.push(Series::legend_key(
        "actual",
        SeriesStyle::ThinLine,
        KEY_GREY,
    ));
    out.push(Series::legend_key("desired", SeriesStyle::Dashed, KEY_GREY));
    out.extend(desired.into_iter().enumerate().map(|(i, points)| {
        Series::new("", points)
            .style(SeriesStyle::Dashed)
            .color(SeriesColor::Palette(i))
    }));
    out.extend(agent_series(actual, SeriesStyle::ThinLine));
    out
}

/// A 2-D figure: title, axis labels, series and axis options.
///
/// Build it with [`Figure::new`] and the chained setters, or fill the public
/// fields directly; render with [`crate::render_svg`] or
/// [`crate::write_svg`].
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title above the plot; empty for none.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The curves, drawn in order (later ones on top).
    pub series: Vec<Series>,
    /// Same data units per pixel on both axes (top views of trajectories).
    /// One automatic or given range is widened around its centre to achieve
    /// it. Ignored when `log_y` is set.
    pub equal_aspect: bool,
    /// Logarithmic (base 10) y axis; points with `y <= 0` are skipped.
    pub log_y: bool,
    /// Fixed x range `(lo, hi)` instead of the automatic one.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range `(lo, hi)` instead of the automatic one.
    pub y_range: Option<(f64, f64)>,
    /// Width and height of the SVG in pixels.
    pub size: (u32, u32),
    /// Draw a legend (right of the plot) if any series has a label.
    pub legend: bool,
    /// Line series longer than this are decimated (see the crate docs);
    /// values below 16 are treated as 16.
    pub max_points: usize,
    /// Marker series with more points than this are thinned to every k-th
    /// point; values below 1 are treated as 1.
    pub max_markers: usize,
}

impl Default for Figure {
    fn default() -> Self {
        Self {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            series: Vec::new(),
            equal_aspect: false,
            log_y: false,
            x_range: None,
            y_range: None,
            size: (800, 500),
            legend: true,
            max_points: 4000,
            max_markers: 400,
        }
    }
}

impl Figure {
    /// An empty 800×500 px figure with the given title.
    pub fn new(title: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            ..Self::default()
        }
    }

    /// Sets the x-axis label.
    #[must_use]
    pub fn x_label(mut self, label: impl Into<String>) -> Self {
        self.x_label = label.into();
        self
    }

    /// Sets the y-axis label.
    #[must_use]
    pub fn y_label(mut self, label: impl Into<String>) -> Self {
        self.y_label = label.into();
        self
    }

    /// Appends one series.
    #[must_use]
    pub fn series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Appends several series.
    #[must_use]
    pub fn extend(mut self, series: impl IntoIterator<Item = Series>) -> Self {
        self.series.extend(series);
        self
    }

    /// Requests equal data units per pixel on both axes.
    #[must_use]
    pub fn equal_aspect(mut self, on: bool) -> Self {
        self.equal_aspect = on;
        self
    }

    /// Requests a logarithmic y axis.
    #[must_use]
    pub fn log_y(mut self, on: bool) -> Self {
        self.log_y = on;
        self
    }

    /// Fixes the x range.
    #[must_use]
    pub fn x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi));
        self
    }

    /// Fixes the y range.
    #[must_use]
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    /// Sets the SVG size in pixels.
    #[must_use]
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.size = (width, height);
        self
    }

    /// Shows or hides the legend.
    #[must_use]
    pub fn legend(mut self, on: bool) -> Self {
        self.legend = on;
        self
    }

    /// Sets the decimation threshold of line series.
    #[must_use]
    pub fn max_points(mut self, n: usize) -> Self {
        self.max_points = n;
        self
    }

    /// Sets the thinning threshold of marker series.
    #[must_use]
    pub fn max_markers(mut self, n: usize) -> Self {
        self.max_markers = n;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agent_series_labels_and_colours_follow_input_order() {
        let s = agent_series(vec![vec![(0.0, 1.0)], vec![(0.0, 2.0)]], SeriesStyle::Line);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].label, "agent 1");
        assert_eq!(s[1].label, "agent 2");
        assert_eq!(s[1].color, SeriesColor::Palette(1));
    }

    #[test]
    fn agent_tracking_pairs_share_a_colour_and_desired_is_drawn_first() {
        let s = agent_tracking(vec![
            (vec![(0.0, 0.0)], vec![(1.0, 1.0)]),
            (vec![(2.0, 2.0)], vec![(3.0, 3.0)]),
        ]);
        assert_eq!(s.len(), 6);
        assert_eq!(s[0].label, "actual");
        assert_eq!(s[1].label, "desired");
        // desired of agent 2, actual of agent 2
        assert_eq!(s[3].color, SeriesColor::Palette(1));
        assert_eq!(s[3].style, SeriesStyle::Dashed);
        assert!(s[3].label.is_empty());
        assert_eq!(s[5].color, SeriesColor::Palette(1));
        assert_eq!(s[5].label, "agent 2");
        assert_eq!(s[5].points, vec![(2.0, 2.0)]);
    }
}
