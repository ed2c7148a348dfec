//! The comparison table of the demo: our numbers ([`DemoMetrics`]) beside the paper's
//! ([`PAPER`]) and the targets, as plain text for the terminal and as Markdown for the report.

use std::fmt::Write as _;

use contactus_core::config::Mode;

use super::analysis::{LOCALIZERS, localizer_name};
use super::metrics::{DemoMetrics, ScanAxisMetrics, StaticModeMetrics};
use super::paper::PAPER;
use super::{Axis, mode_name};

/// One row of the comparison table.
#[derive(Clone, Debug)]
pub struct Row {
    /// Metric.
    pub metric: String,
    /// Ours.
    pub ours: f64,
    /// The paper's (NaN if none).
    pub paper: f64,
    /// The target in words.
    pub target: String,
    /// Met (None: no target).
    pub met: Option<bool>,
}

/// The table of our numbers beside the paper's and the targets, from a demo's metrics.
#[must_use]
pub fn table(m: &DemoMetrics) -> Vec<Row> {
    let mut rows = Vec::new();
    let mut row = |metric: &str, ours: f64, paper: f64, target: &str, met: Option<bool>| {
        rows.push(Row { metric: metric.into(), ours, paper, target: target.into(), met });
    };
    let f3 = m.phantom.force_at_3mm_n;
    let p3 = PAPER.phantom_force_at_3mm_n;
    row("phantom force at 3 mm (N)", f3, p3, "15 +- 0.5", Some((f3 - p3).abs() <= 0.5));
    let l = &m.localize;
    let pl = &PAPER.localize;
    let mut best = f64::INFINITY;
    for name in LOCALIZERS.iter().map(|&x| localizer_name(x)) {
        let e = l.estimator(name);
        let r = e.map_or(f64::NAN, |e| e.rmse_mm);
        best = best.min(r);
        let tag = if name == l.localizer { " (controller)" } else { "" };
        row(&format!("localize RMSE, {name}{tag} (mm)"), r, pl.rmse_mm, "best <= 1.0", None);
        let signed = e.map_or(f64::NAN, |e| e.mean_signed_mm);
        row(&format!("localize mean signed, {name} (mm)"), signed, pl.mean_signed_mm, "", None);
    }
    row("localize RMSE, best estimator (mm)", best, pl.rmse_mm, "<= 1.0", Some(best <= 1.0));
    let s = &m.statics;
    let of = |x: Option<&StaticModeMetrics>, f: fn(&StaticModeMetrics) -> f64| x.map_or(f64::NAN, f);
    for (mode, pp) in [(Mode::Proposed, PAPER.statics.proposed), (Mode::Baseline, PAPER.statics.baseline)] {
        let x = s.mode(mode);
        let name = mode_name(mode);
        let proposed = mode == Mode::Proposed;
        let pos = of(x, |x| x.position_rmse_mm);
        row(
            &format!("static {name}: position RMSE (mm)"),
            pos,
            pp.position_rmse_mm,
            if proposed { "<= 1.0" } else { "" },
            proposed.then_some(pos <= 1.0),
        );
        row(
            &format!("static {name}: lowest point vs desired RMSE (mm)"),
            of(x, |x| x.lowest_point_rmse_mm),
            f64::NAN,
            "",
            None,
        );
        row(
            &format!("static {name}: roll RMSE (deg)"),
            of(x, |x| x.roll_rmse_deg),
            pp.roll_rmse_deg,
            "",
            None,
        );
        row(&format!("static {name}: peak force (N)"), of(x, |x| x.peak_force_n), pp.peak_force_n, "", None);
        let exc = of(x, |x| x.peak_excess_n);
        row(
            &format!("static {name}: peak excess over 15 N (N)"),
            exc,
            pp.peak_excess_n,
            if proposed { "<= 3" } else { "" },
            proposed.then_some(exc <= 3.0),
        );
    }
    let ratio = s.peak_force_ratio.unwrap_or(f64::NAN);
    row(
        "static: peak force proposed / baseline",
        ratio,
        PAPER.statics.peak_force_ratio,
        "<= 0.7",
        Some(ratio <= 0.7),
    );
    if let Some(st) = &s.baseline_static_tare {
        row("static baseline, static tare: position RMSE (mm)", st.position_rmse_mm, f64::NAN, "", None);
        row("static baseline, static tare: settled force (N)", st.settled_force_n, f64::NAN, "", None);
        row("static baseline, static tare: peak force (N)", st.peak_force_n, f64::NAN, "", None);
        let r = of(s.proposed.as_ref(), |x| x.peak_force_n) / st.peak_force_n;
        row("static: peak force proposed / baseline with static tare", r, f64::NAN, "", None);
    }
    for (axis, p) in [(Axis::Y, PAPER.scan.y), (Axis::X, PAPER.scan.x)] {
        let x = m.scan.axis(axis);
        let of = |f: fn(&ScanAxisMetrics) -> f64| x.map_or(f64::NAN, f);
        let up = axis.name().to_uppercase();
        let a = of(|x| x.contact_point.along_rmse_mm);
        row(&format!("scan {up}: along-sweep RMSE (mm)"), a, p.along_rmse_mm, "<= 1.0", Some(a <= 1.0));
        row(
            &format!("scan {up}: along-sweep RMSE, lowest arc point (mm)"),
            of(|x| x.lowest_point.along_rmse_mm),
            f64::NAN,
            "",
            None,
        );
        row(
            &format!("scan {up}: orthogonal RMSE (mm)"),
            of(|x| x.contact_point.orth_rmse_mm),
            p.orth_rmse_mm,
            "",
            None,
        );
        row(
            &format!("scan {up}: normal RMSE (mm)"),
            of(|x| x.contact_point.normal_rmse_mm),
            p.normal_rmse_mm,
            "",
            None,
        );
        for (k, c) in ["X", "Y", "Z"].iter().enumerate() {
            row(
                &format!("scan {up}: max transition excursion {c} (mm)"),
                x.map_or(f64::NAN, |x| x.transition_max_mm[k]),
                p.transition_max_mm[k],
                "",
                None,
            );
        }
    }
    let rtf = m.realtime_factor;
    row("real-time factor (one thread)", rtf, f64::NAN, ">= 20", Some(rtf >= 20.0));
    rows
}

fn cell(v: f64) -> String {
    if v.is_finite() { format!("{v:.3}") } else { "-".into() }
}

/// The table as plain text for the terminal.
#[must_use]
pub fn table_text(rows: &[Row]) -> String {
    let w = rows.iter().map(|r| r.metric.len()).max().unwrap_or(10);
    let mut s =
        format!("{:<w$}  {:>9}  {:>9}  {:<12} {}\n", "metric", "ours", "paper", "target", "met", w = w);
    for r in rows {
        let met = match r.met {
            Some(true) => "yes",
            Some(false) => "NO",
            None => "",
        };
        let _ = writeln!(
            s,
            "{:<w$}  {:>9}  {:>9}  {:<12} {}",
            r.metric,
            cell(r.ours),
            cell(r.paper),
            r.target,
            met,
            w = w
        );
    }
    s
}

/// The table as Markdown.
#[must_use]
pub fn table_markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| metric | ours (sim) | paper (FR3) | target | met |\n| --- | ---: | ---: | --- | --- |\n",
    );
    for r in rows {
        let met = match r.met {
            Some(true) => "yes",
            Some(false) => "**no**",
            None => "",
        };
        let _ =
            writeln!(s, "| {} | {} | {} | {} | {} |", r.metric, cell(r.ours), cell(r.paper), r.target, met);
    }
    s
}
