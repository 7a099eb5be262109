//! Figures like the paper's Figs 10–12: pitch, position and total torque over time for the
//! four controllers on one scenario, the float reference solid and the firmware dashed; and
//! the erratum-1 figure, the additive and the printed position loop on `goto_3m`; and the
//! Monte Carlo histogram of pitch settling times, one panel per controller.
//!
//! Drawn with plotters twice, as SVG and as PNG (an in-memory bitmap encoded with `png`).
//! Text uses the Hack font shipped inside the `epaint_default_fonts` crate through
//! plotters' `ab_glyph` backend, so no system font library is needed.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::runner::TimeSeries;
use crate::suite::BackToBack;

/// One line of every panel of a figure.
pub struct Trace<'a> {
    /// The legend entry (`None`: not in the legend).
    pub label: Option<String>,
    /// The colour's index.
    pub colour: usize,
    /// Dashed (the firmware, or a variant) rather than solid.
    pub dashed: bool,
    /// The run's series.
    pub series: &'a TimeSeries,
}

/// The traces of one scenario's pairs: each controller's colour, float solid, fixed dashed.
pub fn scenario_traces<'a>(pairs: &[&'a BackToBack]) -> Vec<Trace<'a>> {
    pairs
        .iter()
        .enumerate()
        .flat_map(|(colour, pair)| {
            [
                Trace {
                    label: Some(pair.controller.clone()),
                    colour,
                    dashed: false,
                    series: &pair.float.run.series,
                },
                Trace {
                    label: None,
                    colour,
                    dashed: true,
                    series: &pair.fixed.run.series,
                },
            ]
        })
        .collect()
}

/// Figure size, pixels.
pub const SIZE: (u32, u32) = (1000, 900);

/// One colour per controller, in [`crate::ControllerKind::PAPER`] order.
const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

fn register_font() {
    static FONT: Once = Once::new();
    FONT.call_once(|| {
        // The font is a valid TTF compiled into the crate; a failure leaves the
        // default and the drawing then reports the font error.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::HACK_REGULAR,
        );
    });
}

/// A quantity plotted against time.
struct Panel {
    title: &'static str,
    unit: &'static str,
    value: fn(&crate::runner::TimeSeries, usize) -> f64,
}

const PANELS: [Panel; 3] = [
    Panel {
        title: "pitch θ",
        unit: "deg",
        value: |s, i| s.theta[i].to_degrees(),
    },
    Panel {
        title: "position x",
        unit: "m",
        value: |s, i| s.x[i],
    },
    Panel {
        title: "total torque C = CL + CR",
        unit: "N·m",
        value: |s, i| s.cl[i] + s.cr[i],
    },
];

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    traces: &[Trace],
) -> Result<(), String> {
    let error = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(error)?;
    let root = root.titled(title, ("sans-serif", 19)).map_err(error)?;
    let panels = root.split_evenly((PANELS.len(), 1));
    let duration = traces
        .iter()
        .flat_map(|trace| trace.series.t.last())
        .fold(0.0f64, |m, &t| m.max(t))
        .max(1e-3);
    for (panel, area) in PANELS.iter().zip(&panels) {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for trace in traces {
            for i in 0..trace.series.len() {
                let v = (panel.value)(trace.series, i);
                if v.is_finite() {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
        if !(lo.is_finite() && hi.is_finite()) {
            (lo, hi) = (-1.0, 1.0);
        }
        let pad = ((hi - lo) * 0.08).max(1e-3);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .caption(panel.title, ("sans-serif", 16))
            .build_cartesian_2d(0.0..duration, (lo - pad)..(hi + pad))
            .map_err(error)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(panel.unit)
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(error)?;
        for trace in traces {
            let colour = COLOURS[trace.colour % COLOURS.len()];
            let points: Vec<(f64, f64)> = (0..trace.series.len())
                .map(|i| (trace.series.t[i], (panel.value)(trace.series, i)))
                .filter(|(_, v)| v.is_finite())
                .collect();
            if trace.dashed {
                chart
                    .draw_series(DashedLineSeries::new(
                        points,
                        6,
                        4,
                        colour.mix(0.9).stroke_width(1),
                    ))
                    .map_err(error)?;
            } else {
                let drawn = chart
                    .draw_series(LineSeries::new(points, colour.stroke_width(2)))
                    .map_err(error)?;
                if let Some(label) = &trace.label {
                    drawn.label(label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                }
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(error)?;
    }
    root.present().map_err(error)?;
    Ok(())
}

/// A figure plotters can draw on any backend (drawn twice: SVG and PNG).
trait Drawing {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Quantities over time, one panel per quantity.
struct TraceFigure<'a> {
    title: &'a str,
    traces: &'a [Trace<'a>],
}

impl Drawing for TraceFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
        draw(root, self.title, self.traces)
    }
}

/// Writes `<directory>/<name>.svg` and `.png` of a drawing; returns the files written.
fn write_drawing(
    directory: &Path,
    name: &str,
    drawing: &impl Drawing,
) -> Result<Vec<PathBuf>, String> {
    register_font();
    let svg_path = directory.join(format!("{name}.svg"));
    drawing
        .draw(SVGBackend::new(&svg_path, SIZE).into_drawing_area())
        .map_err(|e| format!("{}: {e}", svg_path.display()))?;
    let (w, h) = SIZE;
    let mut buffer = vec![0u8; (w * h * 3) as usize];
    drawing
        .draw(BitMapBackend::with_buffer(&mut buffer, SIZE).into_drawing_area())
        .map_err(|e| format!("{name}.png: {e}"))?;
    let png_path = directory.join(format!("{name}.png"));
    write_png(&png_path, &buffer, SIZE).map_err(|e| format!("{}: {e}", png_path.display()))?;
    Ok(vec![svg_path, png_path])
}

/// Writes `<directory>/<name>.svg` and `.png` with `title` over `traces`; returns the
/// files written.
pub fn write_figure(
    directory: &Path,
    name: &str,
    title: &str,
    traces: &[Trace],
) -> Result<Vec<PathBuf>, String> {
    write_drawing(directory, name, &TraceFigure { title, traces })
}

/// One controller's settling times in a histogram panel.
pub struct SettleTimes<'a> {
    /// The controller.
    pub controller: &'a str,
    /// The float reference's settling time of every draw (`None`: did not settle).
    pub float: &'a [Option<f64>],
    /// The firmware's.
    pub fixed: &'a [Option<f64>],
}

/// Bins of the settling-time histogram.
const HISTOGRAM_BINS: usize = 24;

/// The histogram of settling times: per controller, the float reference as filled bars
/// and the firmware as outlined bars over the same bins; the draws that did not settle
/// are counted in the panel's caption.
struct SettleHistogram<'a> {
    title: &'a str,
    controllers: &'a [SettleTimes<'a>],
}

impl SettleHistogram<'_> {
    /// The bins' upper end: the slowest settling time of any run (at least 1 ms).
    fn span(&self) -> f64 {
        self.controllers
            .iter()
            .flat_map(|c| c.float.iter().chain(c.fixed))
            .flatten()
            .fold(1e-3f64, |m, &t| if t.is_finite() { m.max(t) } else { m })
    }
}

/// Counts per bin of `[0, span]` of the settled draws.
fn bin_counts(times: &[Option<f64>], span: f64) -> Vec<usize> {
    let mut counts = vec![0usize; HISTOGRAM_BINS];
    for &t in times.iter().flatten() {
        if t.is_finite() {
            let bin = ((t / span) * HISTOGRAM_BINS as f64).floor() as usize;
            counts[bin.min(HISTOGRAM_BINS - 1)] += 1;
        }
    }
    counts
}

impl Drawing for SettleHistogram<'_> {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
        let error = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(error)?;
        let root = root.titled(self.title, ("sans-serif", 19)).map_err(error)?;
        let rows = self.controllers.len().div_ceil(2).max(1);
        let panels = root.split_evenly((rows, 2));
        let span = self.span();
        let width = span / HISTOGRAM_BINS as f64;
        for (index, (times, area)) in self.controllers.iter().zip(&panels).enumerate() {
            let colour = COLOURS[index % COLOURS.len()];
            let float = bin_counts(times.float, span);
            let fixed = bin_counts(times.fixed, span);
            let top = float
                .iter()
                .chain(&fixed)
                .copied()
                .max()
                .unwrap_or(0)
                .max(1);
            let unsettled = |side: &[Option<f64>]| side.iter().filter(|t| t.is_none()).count();
            let caption = format!(
                "{}: not settled {} float, {} fixed",
                times.controller,
                unsettled(times.float),
                unsettled(times.fixed)
            );
            let mut chart = ChartBuilder::on(area)
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .caption(caption, ("sans-serif", 15))
                .build_cartesian_2d(0.0..span, 0.0..(top as f64 * 1.1))
                .map_err(error)?;
            chart
                .configure_mesh()
                .x_desc("pitch settling time (s)")
                .y_desc("draws")
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(error)?;
            let bars = |counts: &[usize], style: ShapeStyle| {
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, count)| **count > 0)
                    .map(move |(bin, &count)| {
                        let left = bin as f64 * width;
                        Rectangle::new([(left, 0.0), (left + width, count as f64)], style)
                    })
                    .collect::<Vec<_>>()
            };
            chart
                .draw_series(bars(&float, colour.mix(0.35).filled()))
                .map_err(error)?
                .label("float reference")
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 16, y + 5)], colour.mix(0.35).filled())
                });
            chart
                .draw_series(bars(&fixed, colour.stroke_width(2)))
                .map_err(error)?
                .label("fixed-point firmware")
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 16, y + 5)], colour.stroke_width(2))
                });
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(error)?;
        }
        root.present().map_err(error)?;
        Ok(())
    }
}

/// Writes the Monte Carlo histogram of settling times (`<name>.svg` and `.png`).
pub fn write_settle_histogram(
    directory: &Path,
    name: &str,
    title: &str,
    controllers: &[SettleTimes],
) -> Result<Vec<PathBuf>, String> {
    write_drawing(directory, name, &SettleHistogram { title, controllers })
}

/// The figure of one scenario's pairs (float solid, fixed dashed); returns its title.
pub fn write_scenario_figure(
    directory: &Path,
    scenario: &str,
    pairs: &[&BackToBack],
) -> Result<String, String> {
    let title = format!("{scenario}: float reference (solid) vs fixed-point firmware (dashed)");
    write_figure(directory, scenario, &title, &scenario_traces(pairs))?;
    Ok(title)
}

/// Encodes an RGB8 buffer as PNG.
fn write_png(path: &Path, rgb: &[u8], (w, h): (u32, u32)) -> Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(rgb).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())
}
