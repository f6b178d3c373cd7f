//! Line charts as PNG files: the SIL harness's traces and the trainer's learning curves.
//!
//! One figure is a column of panels sharing the x axis. The font is embedded
//! (`assets/DejaVuSans.ttf`, see `assets/DejaVu-LICENSE`), so a plot has its labels on a
//! machine without system fonts, such as a fresh CI box. Tick labels are as short as
//! their spacing allows (`100000`, not `100000.0`; never `-0`), a series may carry a
//! shaded band (mean +- std over seeds) and faint lines of its own (a seed that went
//! further than the mean), x windows may be shaded (fault windows), and
//! each legend goes into the corner its panel's lines leave emptiest. Only the major
//! grid is drawn, which keeps the files small (a four-panel trace is about 100 KB).

use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";
const WIDTH: u32 = 900;
const PANEL_HEIGHT: u32 = 230;
const TITLE_HEIGHT: u32 = 40;

/// One line: a label for the legend and its points (non-finite points break the line).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// `(x, y)` points in x order.
    pub points: Vec<(f64, f64)>,
    /// A band around the line, `(x, low, high)` in x order (mean +- std over seeds, say),
    /// drawn lightly in the line's colour; empty for none.
    pub band: Vec<(f64, f64, f64)>,
    /// Drawn dashed, in the colour of the series before it: a second view of that
    /// series (what a sensor read of a channel).
    pub dashed: bool,
    /// Further lines, each `(x, y)` in x order, drawn thin and light in the series'
    /// colour with no legend entry: single seeds that went on past where the mean
    /// (`points`) stops, say.
    pub faint: Vec<Vec<(f64, f64)>>,
}

impl Series {
    /// A plain line.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            points,
            ..Series::default()
        }
    }
}

/// One panel: a y axis and the lines drawn on it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Panel {
    /// The y axis's label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// x windows `[start, end)` shaded across the panel (fault windows, say).
    pub shaded: Vec<(f64, f64)>,
}

/// A corner of a panel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Corner {
    UpperLeft,
    UpperRight,
    LowerLeft,
    LowerRight,
}

/// The corner of the box `x` x `y` whose quarter (a third of each side) holds the fewest
/// of `points`: where a legend hides the least. Ties go right, then up.
fn emptiest_corner(points: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Corner {
    let third = |(lo, hi): (f64, f64)| (hi - lo) / 3.0;
    let (dx, dy) = (third(x), third(y));
    let count = |right: bool, up: bool| {
        points
            .iter()
            .filter(|(px, py)| {
                let inside_x = if right {
                    *px >= x.1 - dx
                } else {
                    *px <= x.0 + dx
                };
                let inside_y = if up { *py >= y.1 - dy } else { *py <= y.0 + dy };
                inside_x && inside_y
            })
            .count()
    };
    [
        (Corner::UpperRight, count(true, true)),
        (Corner::LowerRight, count(true, false)),
        (Corner::UpperLeft, count(false, true)),
        (Corner::LowerLeft, count(false, false)),
    ]
    .into_iter()
    .min_by_key(|(_, n)| *n)
    .map_or(Corner::UpperRight, |(c, _)| c)
}

/// A tick label for `v` on an axis whose ticks are about `step` apart: no more decimals
/// than the spacing needs, no trailing `.0`, and no `-0`.
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step.is_finite() && step > 0.0 && step < 1.0 {
        (-step.log10()).ceil().clamp(0.0, 9.0) as usize
    } else {
        0
    };
    let text = format!("{v:.decimals$}");
    let text = if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    };
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".into()
    } else {
        text
    }
}

/// Why a figure could not be drawn or written.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("cannot plot {path}: {reason}")]
pub struct PlotError {
    /// The file that was to be written.
    pub path: String,
    /// What went wrong.
    pub reason: String,
}

/// The range `[lo, hi]` of `values`, widened by 5% (and to a unit range when flat), or
/// `[0, 1]` when there is no finite value.
fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * lo.abs().max(1.0) {
        return (lo - 0.5, hi + 0.5);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// The pieces of a line between its non-finite points: such a point breaks the line,
/// so a fault's gap stays visible.
fn finite_runs(points: &[(f64, f64)]) -> impl Iterator<Item = &[(f64, f64)]> {
    points
        .split(|(x, y)| !(x.is_finite() && y.is_finite()))
        .filter(|run| !run.is_empty())
}

/// A series' line and its faint lines: what the axes must hold.
fn every_point(s: &Series) -> impl Iterator<Item = (f64, f64)> + '_ {
    s.points.iter().chain(s.faint.iter().flatten()).copied()
}

fn color(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    COLORS[i % COLORS.len()]
}

/// Draws `panels` one under the other, sharing the x axis, into the PNG file `path`.
///
/// # Errors
/// [`PlotError`] when there are no panels or the file cannot be written.
pub fn line_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
) -> Result<(), PlotError> {
    let fail = |reason: String| PlotError {
        path: path.display().to_string(),
        reason,
    };
    if panels.is_empty() {
        return Err(fail("nothing to plot".into()));
    }
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    if !REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok())
    {
        return Err(fail("the embedded font does not load".into()));
    }
    let height = TITLE_HEIGHT + PANEL_HEIGHT * panels.len() as u32;
    draw(path, (WIDTH, height), title, x_label, panels).map_err(fail)
}

fn draw(
    path: &Path,
    size: (u32, u32),
    title: &str,
    x_label: &str,
    panels: &[Panel],
) -> Result<(), String> {
    let text = |e: &dyn std::fmt::Display| e.to_string();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| text(&e))?;
    let root = root.titled(title, (FAMILY, 22)).map_err(|e| text(&e))?;
    let areas = root.split_evenly((panels.len(), 1));
    let (x_lo, x_hi) = padded_range(
        panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(every_point)
            .map(|p| p.0),
    );
    for (i, (area, panel)) in areas.iter().zip(panels).enumerate() {
        let (y_lo, y_hi) = padded_range(panel.series.iter().flat_map(every_point).map(|p| p.1));
        let (y_lo, y_hi) = padded_range(
            panel
                .series
                .iter()
                .flat_map(|s| s.band.iter().flat_map(|b| [b.1, b.2]))
                .chain([y_lo, y_hi]),
        );
        let last = i + 1 == panels.len();
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(if last { 40 } else { 20 })
            .y_label_area_size(70)
            .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)
            .map_err(|e| text(&e))?;
        let (x_step, y_step) = ((x_hi - x_lo) / 10.0, (y_hi - y_lo) / 10.0);
        let x_tick = move |v: &f64| tick_label(*v, x_step);
        let y_tick = move |v: &f64| tick_label(*v, y_step);
        let mut mesh = chart.configure_mesh();
        mesh.y_desc(panel.y_label.as_str())
            .label_style((FAMILY, 13))
            .x_label_formatter(&x_tick)
            .y_label_formatter(&y_tick)
            .light_line_style(TRANSPARENT);
        if last {
            mesh.x_desc(x_label);
        }
        mesh.draw().map_err(|e| text(&e))?;
        for &(start, end) in &panel.shaded {
            let window = Rectangle::new(
                [(start.max(x_lo), y_lo), (end.min(x_hi), y_hi)],
                RGBColor(255, 140, 0).mix(0.15).filled(),
            );
            chart.draw_series([window]).map_err(|e| text(&e))?;
        }
        let mut colour = 0;
        for (j, series) in panel.series.iter().enumerate() {
            if j > 0 && !series.dashed {
                colour += 1;
            }
            let c = color(colour);
            if !series.band.is_empty() {
                let outline: Vec<(f64, f64)> = series
                    .band
                    .iter()
                    .map(|b| (b.0, b.2))
                    .chain(series.band.iter().rev().map(|b| (b.0, b.1)))
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect();
                chart
                    .draw_series([Polygon::new(outline, c.mix(0.18).filled())])
                    .map_err(|e| text(&e))?;
            }
            for run in series.faint.iter().flat_map(|line| finite_runs(line)) {
                chart
                    .draw_series(LineSeries::new(
                        run.iter().copied(),
                        c.mix(0.45).stroke_width(1),
                    ))
                    .map_err(|e| text(&e))?;
            }
            for (k, run) in finite_runs(&series.points).enumerate() {
                let drawn = if series.dashed {
                    chart.draw_series(DashedLineSeries::new(
                        run.iter().copied(),
                        4,
                        3,
                        c.stroke_width(1),
                    ))
                } else {
                    chart.draw_series(LineSeries::new(run.iter().copied(), c.stroke_width(1)))
                }
                .map_err(|e| text(&e))?;
                if k == 0 {
                    drawn
                        .label(series.label.as_str())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
                }
            }
        }
        let points: Vec<(f64, f64)> = panel.series.iter().flat_map(every_point).collect();
        chart
            .configure_series_labels()
            .label_font((FAMILY, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(match emptiest_corner(&points, (x_lo, x_hi), (y_lo, y_hi)) {
                Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
                Corner::UpperRight => SeriesLabelPosition::UpperRight,
                Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
                Corner::LowerRight => SeriesLabelPosition::LowerRight,
            })
            .draw()
            .map_err(|e| text(&e))?;
    }
    root.present().map_err(|e| text(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_padded_and_never_empty() {
        assert_eq!(padded_range([0.0, 10.0].into_iter()), (-0.5, 10.5));
        assert_eq!(padded_range([3.0, 3.0].into_iter()), (2.5, 3.5));
        assert_eq!(padded_range([f64::NAN].into_iter()), (0.0, 1.0));
        assert_eq!(
            padded_range([f64::INFINITY, 1.0, 2.0].into_iter()),
            (0.95, 2.05)
        );
    }

    #[test]
    fn tick_labels_are_as_short_as_their_spacing_allows() {
        assert_eq!(tick_label(100_000.0, 10_000.0), "100000");
        assert_eq!(tick_label(-0.0, 1.0), "0");
        assert_eq!(tick_label(-0.000_01, 0.1), "0");
        assert_eq!(tick_label(6.0, 1.0), "6");
        assert_eq!(tick_label(0.25, 0.05), "0.25");
        assert_eq!(tick_label(0.1, 0.1), "0.1");
        assert_eq!(tick_label(-2.5, 0.5), "-2.5");
        assert_eq!(tick_label(0.005, 0.0025), "0.005");
    }

    #[test]
    fn the_legend_goes_where_the_lines_are_not() {
        let (x, y) = ((0.0, 10.0), (0.0, 10.0));
        // a rising line: the upper left and lower right are free; ties go right
        let rising: Vec<_> = (0..=10).map(|i| (f64::from(i), f64::from(i))).collect();
        assert_eq!(emptiest_corner(&rising, x, y), Corner::LowerRight);
        // high on the right, low on the left, and something in the lower right
        let mut other: Vec<_> = (0..=10).map(|i| (f64::from(i), f64::from(i))).collect();
        other.push((9.0, 1.0));
        assert_eq!(emptiest_corner(&other, x, y), Corner::UpperLeft);
    }

    #[test]
    fn writes_a_png_and_reports_an_unwritable_path() {
        let dir = std::env::temp_dir().join(format!("taac-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.png");
        let panel = Panel {
            y_label: "y".into(),
            series: vec![
                Series {
                    band: vec![(0.0, 0.5, 1.5), (2.0, 2.0, 4.0)],
                    ..Series::line("line", vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0)])
                },
                Series {
                    dashed: true,
                    ..Series::line("read", vec![(0.0, 1.1), (2.0, 2.9)])
                },
                Series {
                    faint: vec![vec![(2.0, 3.0), (4.0, f64::NAN), (6.0, 5.0)]],
                    ..Series::line("mean", vec![(0.0, 1.0), (2.0, 3.0)])
                },
            ],
            shaded: vec![(0.5, 1.5)],
        };
        line_panels(&path, "t", "x", std::slice::from_ref(&panel)).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let bad = dir.join("missing").join("p.png");
        let err = line_panels(&bad, "t", "x", &[panel]).unwrap_err();
        assert!(err.to_string().starts_with("cannot plot"), "{err}");
        assert!(line_panels(&path, "t", "x", &[]).is_err());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
