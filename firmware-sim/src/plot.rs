//! Line charts as PNG files: the SIL harness's traces and the trainer's learning curves.
//!
//! One figure is a column of panels sharing the x axis. The font is embedded
//! (`assets/DejaVuSans.ttf`, see `assets/DejaVu-LICENSE`), so a plot has its labels on a
//! machine without system fonts, such as a fresh CI box.

use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";
const WIDTH: u32 = 1000;
const PANEL_HEIGHT: u32 = 280;
const TITLE_HEIGHT: u32 = 40;

/// One line: a label for the legend and its points (non-finite points are left out).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// `(x, y)` points in x order.
    pub points: Vec<(f64, f64)>,
}

/// One panel: a y axis and the lines drawn on it.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// The y axis's label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Where the legend goes: in the corner the lines leave free.
    pub legend: Corner,
}

/// A corner of a panel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Corner {
    /// Top right (for lines that fall or stay low).
    UpperRight,
    /// Bottom right (for lines that rise, such as learning curves).
    LowerRight,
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
    let all_x = || {
        panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| s.points.iter().map(|p| p.0))
    };
    let (x_lo, x_hi) = padded_range(all_x());
    for (i, (area, panel)) in areas.iter().zip(panels).enumerate() {
        let (y_lo, y_hi) = padded_range(
            panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1)),
        );
        let last = i + 1 == panels.len();
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(if last { 40 } else { 20 })
            .y_label_area_size(70)
            .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)
            .map_err(|e| text(&e))?;
        let mut mesh = chart.configure_mesh();
        mesh.y_desc(panel.y_label.as_str())
            .label_style((FAMILY, 13));
        if last {
            mesh.x_desc(x_label);
        }
        mesh.draw().map_err(|e| text(&e))?;
        for (j, series) in panel.series.iter().enumerate() {
            let c = color(j);
            // a non-finite point breaks the line (a fault's gap stays visible)
            let runs = series
                .points
                .split(|(x, y)| !(x.is_finite() && y.is_finite()))
                .filter(|run| !run.is_empty());
            for (k, run) in runs.enumerate() {
                let drawn = chart
                    .draw_series(LineSeries::new(run.iter().copied(), c.stroke_width(1)))
                    .map_err(|e| text(&e))?;
                if k == 0 {
                    drawn
                        .label(series.label.as_str())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
                }
            }
        }
        chart
            .configure_series_labels()
            .label_font((FAMILY, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(match panel.legend {
                Corner::UpperRight => SeriesLabelPosition::UpperRight,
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
    fn writes_a_png_and_reports_an_unwritable_path() {
        let dir = std::env::temp_dir().join(format!("taac-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.png");
        let panel = Panel {
            y_label: "y".into(),
            series: vec![Series {
                label: "line".into(),
                points: vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0)],
            }],
            legend: Corner::LowerRight,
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
