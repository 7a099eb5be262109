//! The report directory: `report.md`, `report.json`, `report.html` (the one-page report,
//! [`crate::html`]) and `figures/` (SVG and PNG of every scenario and of the Monte Carlo
//! histogram of settling times).
//!
//! The report is written in full into a staging directory beside `DIR` and only then
//! committed into it by [`crate::directory`]: a failed run leaves `DIR` as it was, a
//! directory holding a user's files is refused (or, forced, written beside them), and no
//! file twsbr did not write is ever replaced or removed.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use design::certificates::Certificate;

use crate::directory::{DirectoryError, OutputDirectory};
use crate::figures::{
    SettleTimes, Trace, write_figure, write_scenario_figure, write_settle_histogram,
};
use crate::html::Figure;
use crate::suite::{BackToBack, SuiteResult};

/// The markdown report.
pub fn markdown(result: &SuiteResult, figures: &[String]) -> String {
    let mut out = String::new();
    let verdict = if result.passed { "PASS" } else { "FAIL" };
    let _ = writeln!(out, "# twsbr verify: {verdict}\n");
    let _ = writeln!(
        out,
        "Spec `{}`; back-to-back sensor seed {}; Monte Carlo {} draws from base seed {}.\n",
        result.spec, result.options.seed, result.monte_carlo.runs, result.monte_carlo.base_seed
    );
    if !result.failures.is_empty() {
        let _ = writeln!(out, "## Failed checks ({})\n", result.failures.len());
        for failure in &result.failures {
            let _ = writeln!(out, "- {failure}");
        }
        out.push('\n');
    }
    let _ = writeln!(
        out,
        "## Back to back: float reference vs fixed-point firmware\n\n| controller | scenario | passed | float settle (s) | fixed settle (s) | float final x err (m) | fixed final x err (m) | float peak C (N·m) | fixed peak C (N·m) | fixed sat (s) | max abs dtheta (deg) | max abs dx (m) | max abs dtorque (N·m) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let opt =
        |v: Option<f64>, digits: usize| v.map_or("—".to_string(), |v| format!("{v:.digits$}"));
    for r in &result.runs {
        let (f, x) = (&r.float.metrics, &r.fixed.metrics);
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.4} | {:.4} | {:.4} |",
            r.controller,
            r.scenario,
            if r.passed { "pass" } else { "FAIL" },
            opt(f.pitch_settling_time, 2),
            opt(x.pitch_settling_time, 2),
            opt(f.final_position_error, 3),
            opt(x.final_position_error, 3),
            f.peak_total_torque,
            x.peak_total_torque,
            x.saturation_time,
            r.deviation.theta_deg,
            r.deviation.x_m,
            r.deviation.torque_nm
        );
    }
    let _ = writeln!(out, "\n## The paper's claims (float reference)\n");
    if result.paper_claims.is_empty() {
        let _ = writeln!(
            out,
            "None checked: the spec does not declare all of the paper's scenarios ({}).",
            crate::suite::CLAIM_SCENARIOS.join(", ")
        );
    } else {
        let _ = writeln!(
            out,
            "| claim | holds | counts toward pass | evidence |\n|---|---|---|---|"
        );
    }
    for c in &result.paper_claims {
        let _ = writeln!(
            out,
            "| {}: {} | {} | {} | {} |",
            c.name,
            c.statement,
            if c.holds { "yes" } else { "no" },
            if c.checked { "yes" } else { "no (finding)" },
            c.evidence
        );
    }
    if !result.ultimate_bounds.is_empty() {
        let _ = writeln!(
            out,
            "\n## Ultimate bounds beside the noise-free wobble\n\n{}\n\n| law | bound | wobble | bound / wobble | wobble within bound | within target |\n|---|---|---|---|---|---|",
            crate::wobble::method()
        );
        for check in &result.ultimate_bounds {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} |",
                check.law,
                check
                    .theta_bound_deg
                    .map_or("none".into(), |b| format!("{b:.4}°")),
                check
                    .theta_measured_deg
                    .map_or("fell".into(), |m| format!("{m:.5}°")),
                check.ratio.map_or("—".into(), |r| format!("{r:.0}")),
                if check.holds { "yes" } else { "NO" },
                if check.within_target { "yes" } else { "no" }
            );
        }
    }
    let mc = &result.monte_carlo;
    let _ = writeln!(
        out,
        "\n## Monte Carlo\n\n{} draws on `{}`: every parameter with a declared uncertainty uniform in its range, sensor noise and biases from the draw's seed, θ0 uniform in ±{:.1}°. Firmware upright overall: {:.1}%.\n",
        mc.runs,
        mc.scenario,
        mc.theta0_max_deg,
        100.0 * mc.upright_fraction
    );
    let _ = writeln!(
        out,
        "| controller | float upright | float settled | fixed upright | fixed settled | passed |\n|---|---|---|---|---|---|"
    );
    for c in &mc.per_controller {
        let _ = writeln!(
            out,
            "| {} | {:.1}% | {:.1}% | {:.1}% | {:.1}% | {} |",
            c.controller,
            100.0 * c.float.upright_fraction,
            100.0 * c.float.settled_fraction,
            100.0 * c.fixed.upright_fraction,
            100.0 * c.fixed.settled_fraction,
            if c.passed { "pass" } else { "FAIL" }
        );
    }
    let _ = writeln!(
        out,
        "\nWorst firmware runs (failures first, then the slowest to settle); each seed reproduces its draw (`verify::monte_carlo::Draw::from_seed`):\n\n| controller | seed | θ0 (deg) | settle (s) | max abs θ (deg) | settled | failures |\n|---|---|---|---|---|---|---|"
    );
    for c in &mc.per_controller {
        for w in &c.fixed.worst {
            let _ = writeln!(
                out,
                "| {} | {} | {:.2} | {} | {:.2} | {} | {} |",
                c.controller,
                w.draw.seed,
                w.draw.theta0.to_degrees(),
                opt(w.outcome.pitch_settling_time, 2),
                w.outcome.max_abs_theta_deg,
                w.outcome.settled,
                w.outcome.failures.join("; ")
            );
        }
    }
    if !figures.is_empty() {
        let _ = writeln!(out, "\n## Figures\n");
        for name in figures {
            let _ = writeln!(out, "### {name}\n\n![{name}](figures/{name}.svg)\n");
        }
    }
    out
}

/// The pairs of each scenario, in spec order.
fn by_scenario(runs: &[BackToBack]) -> Vec<(String, Vec<&BackToBack>)> {
    let mut out: Vec<(String, Vec<&BackToBack>)> = Vec::new();
    for run in runs {
        match out.iter_mut().find(|(name, _)| *name == run.scenario) {
            Some((_, pairs)) => pairs.push(run),
            None => out.push((run.scenario.clone(), vec![run])),
        }
    }
    out
}

/// The Monte Carlo histogram's file stem in `figures/`.
pub const HISTOGRAM_FIGURE: &str = "monte_carlo_settle_times";

/// Writes the report into `directory`, which [`OutputDirectory::claim`] allowed: whole
/// into a staging directory, then committed (see [`crate::directory`]); returns the files.
/// `certificates` are those of the design the suite ran on, for the HTML page.
pub fn write_report(
    result: &SuiteResult,
    certificates: &[Certificate],
    directory: &OutputDirectory,
) -> Result<Vec<PathBuf>, DirectoryError> {
    let staging = directory.staging()?;
    if let Err(message) = write_into(result, certificates, &staging) {
        directory.discard(&staging);
        return Err(DirectoryError::Io {
            path: directory.path().to_path_buf(),
            message,
        });
    }
    directory.commit(&staging)
}

fn write_into(
    result: &SuiteResult,
    certificates: &[Certificate],
    staging: &Path,
) -> Result<(), String> {
    let figures_dir = staging.join("figures");
    std::fs::create_dir_all(&figures_dir).map_err(|e| format!("{}: {e}", figures_dir.display()))?;
    let mut names = Vec::new();
    let mut scenario_figures = Vec::new();
    for (scenario, pairs) in by_scenario(&result.runs) {
        let title = write_scenario_figure(&figures_dir, &scenario, &pairs)?;
        scenario_figures.push(Figure {
            name: scenario.clone(),
            caption: title,
        });
        names.push(scenario);
    }
    if !result.erratum_runs.is_empty() {
        // Backstepping and sliding mode keep their colours of the scenario figures.
        let colour = |name: &str| {
            if name.starts_with("backstepping") {
                2
            } else {
                3
            }
        };
        let traces: Vec<Trace> = result
            .erratum_runs
            .iter()
            .map(|run| {
                let printed = run.controller.ends_with("(printed)");
                Trace {
                    label: (!printed).then(|| run.controller.clone()),
                    colour: colour(&run.controller),
                    dashed: printed,
                    series: &run.series,
                }
            })
            .collect();
        let name = "erratum1_goto_3m";
        let title = "erratum 1 on goto_3m (ideal sensors): additive position loop (solid) vs printed (dashed)";
        write_figure(&figures_dir, name, title, &traces)?;
        names.push(name.to_string());
        scenario_figures.push(Figure {
            name: name.to_string(),
            caption: title.to_string(),
        });
    }
    let mc = &result.monte_carlo;
    let settle_times: Vec<SettleTimes> = mc
        .per_controller
        .iter()
        .map(|c| SettleTimes {
            controller: &c.controller,
            float: &c.float.settle_times,
            fixed: &c.fixed.settle_times,
        })
        .collect();
    let histogram = Figure {
        name: HISTOGRAM_FIGURE.to_string(),
        caption: format!(
            "Monte Carlo on {}, {} draws: pitch settling time per controller, float reference (filled) and fixed-point firmware (outlined)",
            mc.scenario, mc.runs
        ),
    };
    write_settle_histogram(
        &figures_dir,
        HISTOGRAM_FIGURE,
        &histogram.caption,
        &settle_times,
    )?;
    let json = serde_json::to_string_pretty(result).map_err(|e| e.to_string())?;
    let md = markdown(result, &names);
    let page = crate::html::html(result, certificates, &histogram, &scenario_figures);
    for (file, text) in [
        ("report.json", json),
        ("report.md", md),
        ("report.html", page),
    ] {
        let path = staging.join(file);
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}
