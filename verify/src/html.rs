//! The one-page HTML report, `report.html`, written beside `report.md`: the verdict, the
//! design's certificates, the ultimate bounds beside the noise-free wobble (when the runner
//! computed them), the Monte Carlo summary with its histogram of settling times, the
//! back-to-back table and the scenario figures.
//!
//! It opens from the file system with no server and no network: the style is inline, there
//! is no script, and every figure is an `<img>` of an SVG in the report's own `figures/`,
//! referenced relatively.

use std::fmt::Write as _;

use design::certificates::Certificate;

use crate::suite::SuiteResult;

/// A figure of the report: `figures/<name>.svg` and the caption under it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Figure {
    /// The file stem in `figures/`.
    pub name: String,
    /// The caption.
    pub caption: String,
}

/// The figures' pixel size, as the `<img>` reserves it before the SVG is loaded.
const FIGURE_SIZE: (u32, u32) = crate::figures::SIZE;

/// Text as HTML (the five characters HTML gives a meaning, escaped).
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em auto;max-width:1100px;color:#222;padding:0 1em}\
h1 .pass{color:#1a7f37}h1 .fail{color:#cf222e}\
table{border-collapse:collapse;margin:0.5em 0 1.5em;font-size:0.9em}\
th,td{border:1px solid #ccc;padding:0.25em 0.5em;text-align:left;vertical-align:top}\
th{background:#f3f3f3}td.num{text-align:right;font-variant-numeric:tabular-nums}\
td.yes{color:#1a7f37}td.no{color:#cf222e}\
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #ddd}\
figcaption{font-size:0.9em;color:#555}";

/// A table cell: text escaped, numbers right-aligned, yes/no coloured.
enum Cell {
    Text(String),
    Number(String),
    Verdict(bool, &'static str, &'static str),
}

fn table(out: &mut String, header: &[&str], rows: impl IntoIterator<Item = Vec<Cell>>) {
    out.push_str("<table><thead><tr>");
    for name in header {
        let _ = write!(out, "<th>{}</th>", escape(name));
    }
    out.push_str("</tr></thead><tbody>\n");
    for row in rows {
        out.push_str("<tr>");
        for cell in row {
            let _ = match cell {
                Cell::Text(text) => write!(out, "<td>{}</td>", escape(&text)),
                Cell::Number(text) => write!(out, "<td class=\"num\">{}</td>", escape(&text)),
                Cell::Verdict(ok, yes, no) => write!(
                    out,
                    "<td class=\"{}\">{}</td>",
                    if ok { "yes" } else { "no" },
                    if ok { yes } else { no }
                ),
            };
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody></table>\n");
}

fn optional(value: Option<f64>, digits: usize) -> Cell {
    Cell::Number(value.map_or("—".to_string(), |v| format!("{v:.digits$}")))
}

fn percent(fraction: f64) -> Cell {
    Cell::Number(format!("{:.1}%", 100.0 * fraction))
}

fn figure(out: &mut String, figure: &Figure) {
    let (width, height) = FIGURE_SIZE;
    let _ = writeln!(
        out,
        "<figure id=\"figure-{name}\"><img src=\"figures/{name}.svg\" width=\"{width}\" height=\"{height}\" alt=\"{caption}\"><figcaption>{caption}</figcaption></figure>",
        name = escape(&figure.name),
        caption = escape(&figure.caption),
    );
}

/// The report page. `certificates` are the design's (the one the suite ran on);
/// `histogram` is the Monte Carlo figure and `scenarios` the scenario figures, all in
/// `figures/`.
pub fn html(
    result: &SuiteResult,
    certificates: &[Certificate],
    histogram: &Figure,
    scenarios: &[Figure],
) -> String {
    let mut out = String::new();
    let (verdict, class) = if result.passed {
        ("PASS", "pass")
    } else {
        ("FAIL", "fail")
    };
    let _ = writeln!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>twsbr verify: {verdict} — {spec}</title><style>{STYLE}</style></head><body>",
        spec = escape(&result.spec)
    );
    let _ = writeln!(
        out,
        "<h1>twsbr verify: <span class=\"{class}\">{verdict}</span></h1>\n<p>Spec <code>{}</code>; back-to-back sensor seed {}; Monte Carlo {} draws from base seed {}.</p>",
        escape(&result.spec),
        result.options.seed,
        result.monte_carlo.runs,
        result.monte_carlo.base_seed
    );
    if !result.failures.is_empty() {
        let _ = writeln!(
            out,
            "<h2>Failed checks ({})</h2><ul>",
            result.failures.len()
        );
        for failure in &result.failures {
            let _ = writeln!(out, "<li>{}</li>", escape(failure));
        }
        out.push_str("</ul>\n");
    }

    out.push_str("<h2>Certificates of the design</h2>\n");
    table(
        &mut out,
        &["certificate", "holds", "value", "margin", "proof", "detail"],
        certificates.iter().map(|c| {
            vec![
                Cell::Text(c.name.clone()),
                Cell::Verdict(c.holds, "yes", "no"),
                optional(c.value, 6),
                Cell::Number(format!("{:+.3e}", c.margin)),
                Cell::Verdict(c.rigorous.holds, "proven", "f64 only"),
                Cell::Text(c.detail.clone()),
            ]
        }),
    );

    if !result.ultimate_bounds.is_empty() {
        let _ = writeln!(
            out,
            "<h2>Ultimate bounds beside the noise-free wobble</h2>\n<p>{}</p>",
            escape(&crate::wobble::method())
        );
        table(
            &mut out,
            &[
                "law",
                "bound, °",
                "wobble, °",
                "bound / wobble",
                "wobble within bound",
                "within target",
            ],
            result.ultimate_bounds.iter().map(|check| {
                vec![
                    Cell::Text(check.law.clone()),
                    optional(check.theta_bound_deg, 4),
                    optional(check.theta_measured_deg, 5),
                    optional(check.ratio, 1),
                    Cell::Verdict(check.holds, "yes", "no"),
                    Cell::Verdict(check.within_target, "yes", "no"),
                ]
            }),
        );
    }

    let mc = &result.monte_carlo;
    let _ = writeln!(
        out,
        "<h2>Monte Carlo</h2>\n<p>{} draws on <code>{}</code>: every parameter with a declared uncertainty uniform in its range, sensor noise and biases from the draw's seed, θ0 uniform in ±{:.1}°. Firmware upright overall: {:.1}%.</p>",
        mc.runs,
        escape(&mc.scenario),
        mc.theta0_max_deg,
        100.0 * mc.upright_fraction
    );
    table(
        &mut out,
        &[
            "controller",
            "float upright",
            "float settled",
            "fixed upright",
            "fixed settled",
            "passed",
        ],
        mc.per_controller.iter().map(|c| {
            vec![
                Cell::Text(c.controller.clone()),
                percent(c.float.upright_fraction),
                percent(c.float.settled_fraction),
                percent(c.fixed.upright_fraction),
                percent(c.fixed.settled_fraction),
                Cell::Verdict(c.passed, "pass", "FAIL"),
            ]
        }),
    );
    figure(&mut out, histogram);

    out.push_str("<h2>Back to back: float reference vs fixed-point firmware</h2>\n");
    table(
        &mut out,
        &[
            "controller",
            "scenario",
            "passed",
            "float settle (s)",
            "fixed settle (s)",
            "fixed peak C (N·m)",
            "max |Δθ| (deg)",
            "max |Δx| (m)",
        ],
        result.runs.iter().map(|r| {
            vec![
                Cell::Text(r.controller.clone()),
                Cell::Text(r.scenario.clone()),
                Cell::Verdict(r.passed, "pass", "FAIL"),
                optional(r.float.metrics.pitch_settling_time, 2),
                optional(r.fixed.metrics.pitch_settling_time, 2),
                Cell::Number(format!("{:.3}", r.fixed.metrics.peak_total_torque)),
                Cell::Number(format!("{:.4}", r.deviation.theta_deg)),
                Cell::Number(format!("{:.4}", r.deviation.x_m)),
            ]
        }),
    );

    out.push_str("<h2>Scenarios</h2>\n");
    for scenario in scenarios {
        figure(&mut out, scenario);
    }
    out.push_str("</body></html>\n");
    out
}
