//! The design report as text, for a person; the JSON is the report's serde form.

use std::fmt::Write as _;

use crate::DesignReport;
use crate::certificates::Certificate;
use crate::gains::PolePair;

fn poles(list: &[PolePair]) -> String {
    let items: Vec<String> = list
        .iter()
        .map(|[re, im]| {
            if *im == 0.0 {
                format!("{re:.4}")
            } else {
                format!("{re:.4}{im:+.4}i")
            }
        })
        .collect();
    format!("[{}]", items.join(", "))
}

fn vector(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| format!("{v:.6}")).collect();
    format!("[{}]", items.join(", "))
}

/// Renders the report as readable text.
pub fn render_text(report: &DesignReport) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "design of {}", report.spec);
    let _ = writeln!(out, "\ncontrollability:");
    for c in &report.controllability {
        let _ = writeln!(
            out,
            "  {:<8} rank {}/{}  cond {:.3e}  ({})",
            c.subsystem,
            c.rank,
            c.n,
            c.condition_number,
            c.states.join(", ")
        );
    }
    let _ = writeln!(
        out,
        "\ndiscretization: zero-order hold, Ts = {} s",
        report.discrete.ts
    );
    let controllers = &report.controllers;
    let _ = writeln!(out, "\ngains (u = -K x):");
    if let Some(pp) = &controllers.pole_placement {
        let _ = writeln!(out, "  pole placement  K = {}", vector(&pp.k));
        let _ = writeln!(out, "    requested     {}", poles(&pp.requested_poles));
        let _ = writeln!(
            out,
            "    achieved      {}  (max error {:.2e})",
            poles(&pp.closed_loop_poles),
            pp.max_pole_error
        );
        let _ = writeln!(
            out,
            "    sampled loop  spectral radius {:.6}",
            pp.discrete_spectral_radius
        );
    }
    if let Some(lqr) = &controllers.lqr {
        let _ = writeln!(
            out,
            "  LQR             K = {}  poles {}  (CARE residual {:.1e})",
            vector(&lqr.k),
            poles(&lqr.closed_loop_poles),
            lqr.care_residual
        );
        let _ = writeln!(
            out,
            "    discrete      K = {}  (DARE residual {:.1e})",
            vector(&lqr.k_discrete),
            lqr.dare_residual
        );
    }
    if let Some(pid) = &controllers.pid {
        let _ = writeln!(
            out,
            "  PID multi-loop  K = {} on [{}]",
            vector(&pid.k),
            pid.states.join(", ")
        );
        let _ = writeln!(
            out,
            "    poles (ln z / Ts) {}",
            poles(&pid.closed_loop_poles)
        );
    }
    if let Some(yaw) = &controllers.yaw {
        let _ = writeln!(
            out,
            "  yaw PD          K = {}  poles {}",
            vector(&yaw.k),
            poles(&yaw.closed_loop_poles)
        );
    }
    for synthesis in &controllers.synthesized {
        let gains: Vec<String> = synthesis
            .gains
            .iter()
            .map(|(key, value)| format!("{key} = {value:.6}"))
            .collect();
        let requested: Vec<PolePair> = synthesis.poles.iter().map(|p| [p.re, p.im]).collect();
        let _ = writeln!(
            out,
            "  {:<15} {}  designed from the poles {}\n    ({})",
            synthesis.controller.replace('_', " "),
            gains.join(", "),
            poles(&requested),
            synthesis.method
        );
    }
    if let Some(clamp) = controllers.position_clamp_torque {
        let _ = writeln!(out, "  position PD     clamp |C_X| <= {clamp:.4} N*m");
    }
    if let Some(kalman) = &report.kalman {
        let _ = writeln!(
            out,
            "  Kalman          L = {}  error poles {}  (DARE residual {:.1e})",
            vector(&kalman.gain),
            poles(&kalman.error_poles),
            kalman.dare_residual
        );
    }
    let _ = writeln!(out, "\ncertificates:");
    for c in &report.certificates {
        let verdict = if c.holds { "HOLDS " } else { "FAILS " };
        let _ = writeln!(
            out,
            "  [{verdict}] {:<36} margin {:+.3e}  {}{}",
            c.name,
            c.margin,
            c.evidence(),
            if c.relied_on {
                " (relied on)"
            } else if c.reported_only {
                " (reported only: does not decide the exit code)"
            } else {
                ""
            }
        );
        let _ = writeln!(out, "             {}", c.detail);
        let _ = writeln!(
            out,
            "             {}: {}",
            c.rigorous.method, c.rigorous.detail
        );
    }
    if !report.audit.is_empty() {
        let _ = writeln!(out, "\naudit of published gains:");
        for entry in &report.audit {
            let flag = if entry.flagged { "FLAGGED" } else { "ok" };
            let _ = writeln!(
                out,
                "  [{flag}] {} K = {}",
                entry.name,
                vector(&entry.published_gain)
            );
            let _ = writeln!(out, "           {}", entry.detail);
        }
    }
    if !report.failures.is_empty() {
        let _ = writeln!(out, "\ndesign steps that failed:");
        for failure in &report.failures {
            let _ = writeln!(out, "  {}: {}", failure.step, failure.reason);
        }
    }
    let failing: Vec<&Certificate> = report.certificates.iter().filter(|c| !c.holds).collect();
    if !failing.is_empty() {
        let _ = writeln!(out, "\ncertificates that fail:");
        for c in failing {
            let reason: String = c.detail.chars().take(160).collect();
            let reported = if c.reported_only {
                " (reported only)"
            } else {
                ""
            };
            let _ = writeln!(out, "  {}{reported}: {reason}", c.name);
        }
    }
    let unproven = report.unproven_relied_on();
    if !unproven.is_empty() {
        let _ = writeln!(
            out,
            "\nrelied-on certificates that are only f64-checked (not proven): {}",
            unproven.join(", ")
        );
    }
    let reported = report.failing_reported_only();
    let _ = writeln!(
        out,
        "\n{}",
        match (report.complete(), reported.is_empty()) {
            (true, true) => "design complete: every certificate holds".to_string(),
            (true, false) => format!(
                "design complete: every certificate that decides the exit code holds; reported only, not holding: {}",
                reported.join(", ")
            ),
            (false, _) => "design INCOMPLETE: see the failures above".to_string(),
        }
    );
    out
}
