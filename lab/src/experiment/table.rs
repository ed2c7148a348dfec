//! The comparison table of the demo: three columns of ours — the proposed law under the paper
//! preset, the proposed law under our preset (`Params::contactus`), and the baseline tared once
//! out of contact — beside the paper's numbers ([`PAPER`]) and the targets, as plain text for
//! the terminal and as Markdown for the report. "met" judges our preset's column (the paper
//! preset's where our preset did not run); the paper preset is the reference.

use std::fmt::Write as _;

use super::Axis;
use super::analysis::{LOCALIZERS, localizer_name};
use super::metrics::{DemoMetrics, LocalizeMetrics, ScanAxisMetrics, ScanMetrics, StaticModeMetrics};
use super::paper::PAPER;

/// One row of the comparison table (NaN: not measured / not applicable).
#[derive(Clone, Debug)]
pub struct Row {
    /// Metric.
    pub metric: String,
    /// The proposed law, paper preset.
    pub preset: f64,
    /// The proposed law, our preset.
    pub contactus: f64,
    /// The baseline law tared once out of contact.
    pub baseline_once: f64,
    /// The paper's (NaN if none).
    pub paper: f64,
    /// The target in words.
    pub target: String,
    /// Met (None: no target).
    pub met: Option<bool>,
}

/// A static row: name, metric, the paper's value, target.
type StaticRow = (&'static str, fn(&StaticModeMetrics) -> f64, f64, Target);
/// A scan row: name, metric, the paper's value, target.
type ScanRow = (&'static str, fn(&ScanAxisMetrics) -> f64, f64, Target);

/// A target on one value.
#[derive(Clone, Copy)]
enum Target {
    None,
    AtMost(f64),
    AtLeast(f64),
    Within(f64, f64),
}

impl Target {
    fn words(self) -> String {
        match self {
            Target::None => String::new(),
            Target::AtMost(v) => format!("<= {v}"),
            Target::AtLeast(v) => format!(">= {v}"),
            Target::Within(c, h) => format!("{c} +- {h}"),
        }
    }
    fn met(self, v: f64) -> Option<bool> {
        match self {
            Target::None => None,
            Target::AtMost(t) => Some(v <= t),
            Target::AtLeast(t) => Some(v >= t),
            Target::Within(c, h) => Some((v - c).abs() <= h),
        }
    }
}

/// The table from a demo's metrics.
#[must_use]
pub fn table(m: &DemoMetrics) -> Vec<Row> {
    let mut rows = Vec::new();
    let nan = f64::NAN;
    let ours = m.contactus.as_ref();
    let mut row = |metric: &str, preset: f64, contactus: f64, baseline_once: f64, paper: f64, t: Target| {
        let judged = if contactus.is_nan() { preset } else { contactus };
        rows.push(Row {
            metric: metric.into(),
            preset,
            contactus,
            baseline_once,
            paper,
            target: t.words(),
            met: t.met(judged),
        });
    };
    let f3 = m.phantom.force_at_3mm_n;
    row("phantom force at 3 mm (N)", f3, nan, nan, PAPER.phantom_force_at_3mm_n, Target::Within(15.0, 0.5));

    // Localisation: every estimator on each preset's own rolling frames.
    let pl = &PAPER.localize;
    let loc = |l: &LocalizeMetrics, name: &str, f: fn(&super::metrics::EstimatorMetrics) -> f64| {
        l.estimator(name).map_or(nan, f)
    };
    let mut best = (f64::INFINITY, f64::INFINITY);
    for name in LOCALIZERS.iter().map(|&x| localizer_name(x)) {
        let a = loc(&m.localize, name, |e| e.rmse_mm);
        let b = ours.map_or(nan, |o| loc(&o.localize, name, |e| e.rmse_mm));
        best = (best.0.min(a), best.1.min(b));
        let mut tag = String::new();
        if name == m.localize.localizer {
            tag.push_str(" [paper preset's]");
        }
        if ours.is_some_and(|o| o.localizer == name) {
            tag.push_str(" [our preset's]");
        }
        row(&format!("localize RMSE, {name}{tag} (mm)"), a, b, nan, pl.rmse_mm, Target::None);
        let sa = loc(&m.localize, name, |e| e.mean_signed_mm);
        let sb = ours.map_or(nan, |o| loc(&o.localize, name, |e| e.mean_signed_mm));
        row(&format!("localize mean signed, {name} (mm)"), sa, sb, nan, pl.mean_signed_mm, Target::None);
    }
    let best_b = if ours.is_some() { best.1 } else { nan };
    row("localize RMSE, best estimator (mm)", best.0, best_b, nan, pl.rmse_mm, Target::AtMost(1.0));

    // Static rolling.
    let s = &m.statics;
    let sp = s.proposed.as_ref();
    let so = ours.and_then(|o| o.statics.proposed.as_ref());
    let sb = s.baseline_static_tare.as_ref();
    let of = |x: Option<&StaticModeMetrics>, f: fn(&StaticModeMetrics) -> f64| x.map_or(nan, f);
    let pp = PAPER.statics.proposed;
    let statics: [StaticRow; 9] = [
        (
            "position RMSE, controller's p_C (mm)",
            |x| x.position_rmse_mm,
            pp.position_rmse_mm,
            Target::AtMost(1.0),
        ),
        (
            "lowest arc point vs desired RMSE, truth (mm)",
            |x| x.lowest_point_rmse_mm,
            nan,
            Target::AtMost(1.0),
        ),
        ("roll RMSE (deg)", |x| x.roll_rmse_deg, pp.roll_rmse_deg, Target::AtMost(0.36)),
        ("peak force (N)", |x| x.peak_force_n, pp.peak_force_n, Target::None),
        ("peak excess over 15 N (N)", |x| x.peak_excess_n, pp.peak_excess_n, Target::AtMost(3.0)),
        ("plate force RMSE about 15 N (N)", |x| x.plate_rmse_n, nan, Target::None),
        ("plate force min over the roll (N)", |x| x.plate_min_n, nan, Target::AtLeast(13.0)),
        ("plate force max over the roll (N)", |x| x.plate_max_n, nan, Target::AtMost(17.0)),
        ("settled force before the roll (N)", |x| x.settled_force_n, nan, Target::None),
    ];
    for (name, f, paper, t) in statics {
        row(&format!("static: {name}"), of(sp, f), of(so, f), of(sb, f), paper, t);
    }
    let b = s.baseline.as_ref();
    let pb = PAPER.statics.baseline;
    let untared: [StaticRow; 6] = [
        ("position RMSE (mm)", |x| x.position_rmse_mm, pb.position_rmse_mm, Target::None),
        ("roll RMSE (deg)", |x| x.roll_rmse_deg, pb.roll_rmse_deg, Target::None),
        ("peak force (N)", |x| x.peak_force_n, pb.peak_force_n, Target::None),
        ("plate force RMSE about 15 N (N)", |x| x.plate_rmse_n, nan, Target::None),
        ("plate force min over the roll (N)", |x| x.plate_min_n, nan, Target::None),
        ("plate force max over the roll (N)", |x| x.plate_max_n, nan, Target::None),
    ];
    for (name, f, paper, t) in untared {
        row(&format!("static baseline, untared: {name}"), of(b, f), nan, nan, paper, t);
    }
    let peak_b = of(b, |x| x.peak_force_n);
    let peak_bo = of(sb, |x| x.peak_force_n);
    row(
        "static: peak force / untared baseline's",
        of(sp, |x| x.peak_force_n) / peak_b,
        of(so, |x| x.peak_force_n) / peak_b,
        nan,
        PAPER.statics.peak_force_ratio,
        Target::AtMost(0.7),
    );
    row(
        "static: peak force / baseline tared once's",
        of(sp, |x| x.peak_force_n) / peak_bo,
        of(so, |x| x.peak_force_n) / peak_bo,
        nan,
        nan,
        Target::AtMost(0.7),
    );

    // Scans.
    let axis = |sm: Option<&ScanMetrics>, a: Axis, f: fn(&ScanAxisMetrics) -> f64| {
        sm.and_then(|s| s.axis(a)).map_or(nan, f)
    };
    for (a, p) in [(Axis::Y, PAPER.scan.y), (Axis::X, PAPER.scan.x)] {
        let up = a.name().to_uppercase();
        let so = ours.map(|o| &o.scan);
        let scans: [ScanRow; 4] = [
            (
                "along-sweep RMSE, controller's p_C (mm)",
                |x| x.contact_point.along_rmse_mm,
                p.along_rmse_mm,
                Target::AtMost(1.0),
            ),
            (
                "along-sweep RMSE, lowest arc point (mm)",
                |x| x.lowest_point.along_rmse_mm,
                nan,
                Target::AtMost(1.0),
            ),
            ("orthogonal RMSE, p_C (mm)", |x| x.contact_point.orth_rmse_mm, p.orth_rmse_mm, Target::None),
            ("normal RMSE, p_C (mm)", |x| x.contact_point.normal_rmse_mm, p.normal_rmse_mm, Target::None),
        ];
        for (name, f, paper, t) in scans {
            row(&format!("scan {up}: {name}"), axis(Some(&m.scan), a, f), axis(so, a, f), nan, paper, t);
        }
        let ex: [fn(&ScanAxisMetrics) -> f64; 3] =
            [|x| x.transition_max_mm[0], |x| x.transition_max_mm[1], |x| x.transition_max_mm[2]];
        for (k, c) in ["X", "Y", "Z"].iter().enumerate() {
            row(
                &format!("scan {up}: max transition excursion {c}, p_C (mm)"),
                axis(Some(&m.scan), a, ex[k]),
                axis(so, a, ex[k]),
                nan,
                p.transition_max_mm[k],
                Target::None,
            );
        }
        row(
            &format!("scan {up}: peak force (N)"),
            axis(Some(&m.scan), a, |x| x.peak_force_n),
            axis(so, a, |x| x.peak_force_n),
            nan,
            nan,
            Target::None,
        );
    }
    // Counts over all runs: (name, the paper preset's runs, ours, target).
    let counts = [
        (
            "faults latched",
            m.run.faults.len() as u64,
            ours.map(|o| o.faults.len() as u64),
            Target::AtMost(0.0),
        ),
        (
            "cycles with a joint at tau_max",
            m.run.torque_limit_hits,
            ours.map(|o| o.torque_limit_hits),
            Target::AtMost(0.0),
        ),
        (
            "cycles at the torque rate bound",
            m.run.torque_rate_hits,
            ours.map(|o| o.torque_rate_hits),
            Target::None,
        ),
    ];
    for (name, a, b, t) in counts {
        row(&format!("{name} (all runs)"), a as f64, b.map_or(nan, |b| b as f64), nan, nan, t);
    }
    let rtf = m.realtime_factor;
    row("real-time factor (one thread, paper preset)", rtf, nan, nan, nan, Target::AtLeast(20.0));
    rows
}

fn cell(v: f64) -> String {
    if v.is_finite() { format!("{v:.3}") } else { "-".into() }
}

fn met_word(m: Option<bool>, no: &'static str) -> &'static str {
    match m {
        Some(true) => "yes",
        Some(false) => no,
        None => "",
    }
}

/// The table as plain text for the terminal.
#[must_use]
pub fn table_text(rows: &[Row]) -> String {
    let w = rows.iter().map(|r| r.metric.len()).max().unwrap_or(10);
    let mut s = format!(
        "{:<w$}  {:>9}  {:>9}  {:>9}  {:>9}  {:<11} {}\n",
        "metric",
        "paper-pre",
        "contactus",
        "base-once",
        "paper",
        "target",
        "met",
        w = w
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<w$}  {:>9}  {:>9}  {:>9}  {:>9}  {:<11} {}",
            r.metric,
            cell(r.preset),
            cell(r.contactus),
            cell(r.baseline_once),
            cell(r.paper),
            r.target,
            met_word(r.met, "NO"),
            w = w
        );
    }
    s
}

/// The table as Markdown.
#[must_use]
pub fn table_markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| metric | paper preset (sim) | contactus preset (sim) | baseline tared once (sim) | paper (FR3) | target | met (contactus) |\n\
         | --- | ---: | ---: | ---: | ---: | --- | --- |\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            r.metric,
            cell(r.preset),
            cell(r.contactus),
            cell(r.baseline_once),
            cell(r.paper),
            r.target,
            met_word(r.met, "**no**")
        );
    }
    s
}
