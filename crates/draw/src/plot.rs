//! Charts of catalogue data drawn with `plotters` to SVG (PNG by rasterising it, as the
//! pictures of [`crate::render`]): series of points or lines with a legend, linear or logarithmic
//! axes, and fitted lines drawn over the data.

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use std::ops::Range;

/// One data set of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// (x, y) points, in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Draw as markers instead of a line.
    pub markers: bool,
    /// Dashed line, e.g. a fit over the data.
    pub dashed: bool,
    /// The colour.
    pub colour: Colour,
}

/// The colour of a series.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Colour {
    /// The palette colour of the series' position in the chart.
    #[default]
    Auto,
    /// This palette colour, e.g. a fit's in the colour of the data it was fitted to.
    Palette(usize),
    /// Black, for a line through all the data.
    Black,
}

impl Series {
    /// A solid line through `points`.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            markers: false,
            dashed: false,
            colour: Colour::Auto,
        }
    }

    /// A marker at each of `points`.
    pub fn markers(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            markers: true,
            ..Self::line(label, points)
        }
    }

    /// A dashed line through `points`, e.g. a fit over the data.
    pub fn dashed(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            dashed: true,
            ..Self::line(label, points)
        }
    }

    /// The same series in `colour`.
    pub fn coloured(self, colour: Colour) -> Self {
        Self { colour, ..self }
    }
}

/// Which corner of the plot the legend takes: the one the data leave free.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Upper right (decaying distributions).
    #[default]
    UpperRight,
    /// Upper left.
    UpperLeft,
    /// Lower right (curves that rise and level off).
    LowerRight,
    /// Lower left.
    LowerLeft,
}

/// A chart: axes with labels (units included), series, and a title.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The same scale on both axes, centred on the origin (polar curves).
    pub equal_axes: bool,
    /// Where the legend goes.
    pub legend: Legend,
    /// Data sets.
    pub series: Vec<Series>,
}

/// A chart that cannot be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Nothing to draw on the axes asked for.
    #[error("nothing to plot: {0}")]
    Empty(String),
    /// The drawing backend failed.
    #[error("drawing the chart: {0}")]
    Draw(String),
}

fn draw_err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Draw(format!("{e:?}"))
}

/// Range of the finite values (positive ones only on a log axis), padded by 5 % (a factor on
/// a log axis); `None` when there are none.
fn range(values: impl Iterator<Item = f64>, log: bool) -> Option<Range<f64>> {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return None;
    }
    Some(if log {
        let (lo, hi) = if hi > lo {
            (lo, hi)
        } else {
            (lo / 2.0, hi * 2.0)
        };
        let pad = (hi / lo).powf(0.05);
        lo / pad..hi * pad
    } else {
        let span = if hi > lo { hi - lo } else { lo.abs().max(1.0) };
        lo - 0.05 * span..hi + 0.05 * span
    })
}

/// `v`, or 0 where it is the rounding noise of a linear axis' zero (−3e-17 on an axis of 1).
fn zeroed(v: f64, span: f64, log: bool) -> f64 {
    if !log && v.abs() < 1e-9 * span.abs() {
        0.0
    } else {
        v
    }
}

/// A tick label: plain digits for moderate values, `2e-5` style for the others, never the
/// rounding noise of a log axis' tick positions (9.999999999999999e-6).
fn tick(v: &f64) -> String {
    let v = *v;
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e5).contains(&v.abs()) {
        let t = format!("{v:.3}");
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        // The fewest digits that give the tick's value back (to 10⁻⁹), so that neighbouring
        // ticks of a linear axis (8.5e-3, 9e-3) stay apart.
        (0..4)
            .map(|d| format!("{v:.d$e}"))
            .find(|t| {
                t.parse::<f64>()
                    .is_ok_and(|x| (x - v).abs() <= 1e-9 * v.abs())
            })
            .unwrap_or_else(|| format!("{v:.3e}"))
    }
}

impl Chart {
    /// The chart as SVG text, `size` = (width, height) in pixels.
    pub fn to_svg(&self, size: (u32, u32)) -> Result<String, PlotError> {
        figure_svg(std::slice::from_ref(self), size)
    }

    fn draw_on(&self, area: &Area<'_>) -> Result<(), PlotError> {
        let points = || self.series.iter().flat_map(|s| s.points.iter());
        let xr = range(points().map(|p| p.0), self.log_x)
            .ok_or_else(|| PlotError::Empty(format!("no finite {} values", self.x_label)))?;
        let yr = range(points().map(|p| p.1), self.log_y)
            .ok_or_else(|| PlotError::Empty(format!("no finite {} values", self.y_label)))?;
        let (xr, yr) = if self.equal_axes {
            let m = [xr.start, xr.end, yr.start, yr.end]
                .iter()
                .fold(0.0f64, |a, v| a.max(v.abs()));
            (-m..m, -m..m)
        } else {
            (xr, yr)
        };
        let spans = (xr.end - xr.start, yr.end - yr.start);
        match (self.log_x, self.log_y) {
            (false, false) => self.draw(area, xr, yr, spans),
            (true, false) => self.draw(area, xr.log_scale(), yr, spans),
            (false, true) => self.draw(area, xr, yr.log_scale(), spans),
            (true, true) => self.draw(area, xr.log_scale(), yr.log_scale(), spans),
        }
    }

    /// Draw on `root` with axes `x` and `y`; `spans` are the axes' linear extents, below a
    /// billionth of which a tick position is the rounding noise of zero. One plotters chart
    /// context built and filled in order (mesh, series, legend); kept whole because that
    /// context's type depends on both axes' coordinate types, which every helper would repeat.
    fn draw<X, Y>(&self, root: &Area<'_>, x: X, y: Y, spans: (f64, f64)) -> Result<(), PlotError>
    where
        X: AsRangedCoord<Value = f64>,
        Y: AsRangedCoord<Value = f64>,
        X::CoordDescType: ValueFormatter<f64>,
        Y::CoordDescType: ValueFormatter<f64>,
    {
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(46)
            .y_label_area_size(72)
            .build_cartesian_2d(x, y)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_label_formatter(&|v| tick(&zeroed(*v, spans.0, self.log_x)))
            .y_label_formatter(&|v| tick(&zeroed(*v, spans.1, self.log_y)))
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(draw_err)?;
        let visible = |p: &(f64, f64)| {
            p.0.is_finite()
                && p.1.is_finite()
                && (!self.log_x || p.0 > 0.0)
                && (!self.log_y || p.1 > 0.0)
        };
        for (k, s) in self.series.iter().enumerate() {
            let colour = match s.colour {
                Colour::Auto => palette(k),
                Colour::Palette(c) => palette(c),
                Colour::Black => BLACK.to_rgba(),
            };
            let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(visible).collect();
            let legend = move |(x, y): (i32, i32)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            };
            if s.markers {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                    .map_err(draw_err)?
                    .label(&s.label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
            } else if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 6, 4, colour.stroke_width(2)))
                    .map_err(draw_err)?
                    .label(&s.label)
                    .legend(move |(x, y)| {
                        let style = colour.stroke_width(2);
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (7, 0)], style)
                            + PathElement::new(vec![(13, 0), (20, 0)], style)
                    });
            } else {
                chart
                    .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                    .map_err(draw_err)?
                    .label(&s.label)
                    .legend(legend);
            }
        }
        if self.series.iter().any(|s| !s.label.is_empty()) {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .position(match self.legend {
                    Legend::UpperRight => SeriesLabelPosition::UpperRight,
                    Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
                    Legend::LowerRight => SeriesLabelPosition::LowerRight,
                    Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
                })
                .draw()
                .map_err(draw_err)?;
        }
        Ok(())
    }
}

/// The `k`th colour of a ten-colour palette readable on white (matplotlib's "tab10"), then the
/// same hues lighter and darker for further series.
fn palette(k: usize) -> RGBAColor {
    const TAB10: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    let (r, g, b) = TAB10[k % 10];
    let c = RGBColor(r, g, b);
    match (k / 10) % 3 {
        0 => c.to_rgba(),
        1 => RGBColor(r / 2, g / 2, b / 2).to_rgba(),
        _ => c.mix(0.55),
    }
}

/// The drawing area of one panel.
type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// Charts side by side in one figure of `size` = (width, height) pixels, as SVG text: e.g. the
/// two projections of the critical state line (e–p′ and q–p′).
pub fn figure_svg(charts: &[Chart], size: (u32, u32)) -> Result<String, PlotError> {
    if charts.is_empty() {
        return Err(PlotError::Empty("a figure without charts".into()));
    }
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let panels = root.split_evenly((1, charts.len()));
        for (chart, panel) in charts.iter().zip(&panels) {
            chart.draw_on(panel)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(text)
}

/// Write `charts`, side by side, to `path`: SVG for a `.svg` file, else PNG; the file is
/// replaced only once the image is complete.
pub fn write_chart(
    charts: &[Chart],
    size: (u32, u32),
    path: &std::path::Path,
) -> anyhow::Result<()> {
    use anyhow::Context;
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let svg_file = match extension.as_deref() {
        Some("svg") => true,
        Some("png") => false,
        other => anyhow::bail!(
            "{}: a chart is written as PNG or SVG, chosen by the file's extension; {} \
             (name it e.g. {})",
            path.display(),
            match other {
                Some(e) => format!(".{e} is neither"),
                None => "it has none".into(),
            },
            path.with_extension("png").display()
        ),
    };
    let svg = figure_svg(charts, size)?;
    let bytes = if svg_file {
        svg.into_bytes()
    } else {
        crate::render::svg_to_png(&svg)?
    };
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, &bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_file_is_png_or_svg_by_its_extension() {
        let dir = tempfile::tempdir().expect("tempdir");
        for name in ["p.jpg", "p"] {
            let path = dir.path().join(name);
            let e = write_chart(&[], (100, 100), &path).expect_err(name);
            assert!(e.to_string().contains("PNG or SVG"), "{e}");
            assert!(!path.exists());
        }
    }

    #[test]
    fn tick_labels_hide_the_rounding_of_log_positions() {
        assert_eq!(tick(&9.999999999999999e-6), "1e-5");
        assert_eq!(tick(&0.001), "1e-3");
        assert_eq!(tick(&20.0), "20");
        assert_eq!(tick(&0.25), "0.25");
        assert_eq!(tick(&zeroed(-3e-17, 1.0, false)), "0");
        assert_eq!(tick(&zeroed(2e-15, 1e-14, false)), "2e-15");
        assert_eq!(tick(&0.0085), "8.5e-3");
        assert_eq!(tick(&0.009), "9e-3");
    }

    #[test]
    fn a_log_range_keeps_only_positive_values_and_pads_by_a_factor() {
        let r = range([0.0, -1.0, 10.0, 1000.0].into_iter(), true).expect("range");
        assert!(r.start < 10.0 && r.start > 5.0, "{r:?}");
        assert!(r.end > 1000.0 && r.end < 2000.0, "{r:?}");
        assert!(range([0.0, -1.0].into_iter(), true).is_none());
        let r = range([2.0, 2.0].into_iter(), false).expect("range");
        assert!(r.start < 2.0 && r.end > 2.0);
    }
}
