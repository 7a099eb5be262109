//! Figures like the paper's Figs 10–12: pitch, position and total torque over time for the
//! four controllers on one scenario, the float reference solid and the firmware dashed; and
//! the erratum-1 figure, the additive and the printed position loop on `goto_3m`.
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

/// Writes `<directory>/<name>.svg` and `.png` with `title` over `traces`; returns the
/// files written.
pub fn write_figure(
    directory: &Path,
    name: &str,
    title: &str,
    traces: &[Trace],
) -> Result<Vec<PathBuf>, String> {
    register_font();
    let svg_path = directory.join(format!("{name}.svg"));
    draw(
        SVGBackend::new(&svg_path, SIZE).into_drawing_area(),
        title,
        traces,
    )
    .map_err(|e| format!("{}: {e}", svg_path.display()))?;
    let (w, h) = SIZE;
    let mut buffer = vec![0u8; (w * h * 3) as usize];
    draw(
        BitMapBackend::with_buffer(&mut buffer, SIZE).into_drawing_area(),
        title,
        traces,
    )
    .map_err(|e| format!("{name}.png: {e}"))?;
    let png_path = directory.join(format!("{name}.png"));
    write_png(&png_path, &buffer, SIZE).map_err(|e| format!("{}: {e}", png_path.display()))?;
    Ok(vec![svg_path, png_path])
}

/// The figure of one scenario's pairs (float solid, fixed dashed).
pub fn write_scenario_figure(
    directory: &Path,
    scenario: &str,
    pairs: &[&BackToBack],
) -> Result<Vec<PathBuf>, String> {
    write_figure(
        directory,
        scenario,
        &format!("{scenario}: float reference (solid) vs fixed-point firmware (dashed)"),
        &scenario_traces(pairs),
    )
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
