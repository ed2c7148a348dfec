//! `contactus log export FILE --csv DIR`: an MCAP run log to one CSV file per topic.
//! `contactus log summary FILE [--json]`: what a person asks of a run first (duration, loop
//! rate, success rate, faults, contact, force, stream rate and latency, losses).
//!
//! `/contactus/cycle` becomes `DIR/cycle.csv`, `/contactus/measurement` `measurement.csv`,
//! `/contactus/event` `event.csv`. The first column is `log_time_ns` (wall clock); nested
//! values are flattened (`o_p_c_0`, `loc.theta`), a `null` leaves its columns empty. A
//! truncated log exports what it holds and says where reading stopped (exit status 1).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Subcommand};
use serde_json::Value;

use crate::telemetry::read_log;

/// Long help of `contactus log`.
pub const LONG_ABOUT: &str = "Run logs (MCAP, written by `contactus run --log`).\n\n\
`contactus log export run.mcap --csv out/` writes out/cycle.csv, out/measurement.csv and \
out/event.csv (one row per message, nested values flattened, log_time_ns first). \
`contactus log summary run.mcap` prints duration, loop rate, command success rate, faults, time \
in contact, tared force (median, p99, max), stream rate and latency, and what was dropped.";

/// `contactus log`.
#[derive(Debug, Args)]
pub struct LogArgs {
    #[command(subcommand)]
    command: LogCommand,
}

#[derive(Debug, Subcommand)]
enum LogCommand {
    /// Export a log to CSV, one file per topic.
    Export {
        /// The MCAP log.
        file: PathBuf,
        /// Output directory (created if missing).
        #[arg(long, value_name = "DIR")]
        csv: PathBuf,
    },
    /// Print a summary of a run.
    Summary {
        /// The MCAP log.
        file: PathBuf,
        /// One JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `contactus log`.
pub fn run(args: &LogArgs) -> ExitCode {
    match &args.command {
        LogCommand::Summary { file, json } => match read_log(file) {
            Ok(log) => {
                let s = summarize(&log);
                if *json {
                    println!("{}", serde_json::to_string_pretty(&s).unwrap_or_default());
                } else {
                    print!("{}", s.table());
                }
                if let Some(e) = log.damage_line() {
                    eprintln!(
                        "warning: {}: the log is damaged, reading stopped early or skipped a part: {e} (the summary covers what was read)",
                        file.display()
                    );
                    ExitCode::from(super::EXIT_FAILURE)
                } else {
                    ExitCode::SUCCESS
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(super::EXIT_FAILURE)
            }
        },
        LogCommand::Export { file, csv } => match export(file, csv) {
            Ok(report) => {
                for line in &report.lines {
                    println!("{line}");
                }
                if let Some(e) = report.error {
                    eprintln!(
                        "warning: {}: the log is damaged, reading stopped early or skipped a part: {e}",
                        file.display()
                    );
                    ExitCode::from(super::EXIT_FAILURE)
                } else {
                    ExitCode::SUCCESS
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(super::EXIT_FAILURE)
            }
        },
    }
}

/// A run in numbers (`contactus log summary`). Times are robot seconds unless named wall;
/// forces are the tared, filtered force magnitude at E, N. `None`: the log has no such data.
#[derive(Debug, Default, serde::Serialize)]
pub struct Summary {
    /// Cycle records read.
    pub records: usize,
    /// Robot time from the first to the last cycle record, s.
    pub duration_s: Option<f64>,
    /// Loop cycles per wall-clock second, from the records' cycle counters and log times.
    pub loop_rate_hz: Option<f64>,
    /// `control_command_success_rate`: minimum and median over the records.
    pub success_rate_min: Option<f64>,
    /// Median success rate.
    pub success_rate_median: Option<f64>,
    /// Distinct core faults in the records, in order of appearance.
    pub faults: Vec<String>,
    /// Share of records with image contact, 0..=1.
    pub contact_share: Option<f64>,
    /// Share of records with a stale stream, 0..=1.
    pub stale_share: Option<f64>,
    /// Tared force: median, 99th percentile and maximum, N.
    pub force_median_n: Option<f64>,
    /// 99th percentile (nearest rank).
    pub force_p99_n: Option<f64>,
    /// Maximum.
    pub force_max_n: Option<f64>,
    /// Measurements logged.
    pub measurements: usize,
    /// Frame images logged (`/contactus/frame`).
    pub frames: usize,
    /// Input records (`/contactus/input`: what `contactus replay` re-runs).
    pub input_records: usize,
    /// Measurements per robot second over the run.
    pub stream_rate_hz: Option<f64>,
    /// Hand-off time minus acquisition time, median and 99th percentile, s; the hand-off's wall
    /// time is put on the robot clock with the median pairing of the cycle records.
    pub latency_median_s: Option<f64>,
    /// 99th percentile.
    pub latency_p99_s: Option<f64>,
    /// Events by level.
    pub events_info: usize,
    /// Warnings.
    pub events_warn: usize,
    /// Errors.
    pub events_error: usize,
    /// The run's last line (`run ended: ...` or `run failed: ...`), with the frame counts.
    pub outcome: Option<String>,
    /// Events about lost data: measurements dropped or not handed off, frames refused, cycle
    /// records dropped by the writer.
    pub losses: Vec<String>,
}

/// Nearest-rank percentile `q` in 0..=1 of sorted values.
pub(crate) fn percentile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted.get(rank - 1).copied()
}

/// The finite values, ascending.
pub(crate) fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    v
}

/// Summarises a read log.
#[must_use]
pub fn summarize(log: &crate::telemetry::LogContents) -> Summary {
    let empty = Vec::new();
    let cycles = log.topics.get(crate::telemetry::TOPIC_CYCLE).unwrap_or(&empty);
    let meas = log.topics.get(crate::telemetry::TOPIC_MEASUREMENT).unwrap_or(&empty);
    let events = log.topics.get(crate::telemetry::TOPIC_EVENT).unwrap_or(&empty);
    let num = |v: &Value, k: &str| v.get(k).and_then(Value::as_f64);
    let flag = |v: &Value, k: &str| v.get(k).and_then(Value::as_bool).unwrap_or(false);
    let mut s = Summary {
        records: cycles.len(),
        measurements: meas.len(),
        frames: log.frames,
        input_records: log.inputs.len(),
        ..Summary::default()
    };
    let t: Vec<f64> = cycles.iter().filter_map(|(_, v)| num(v, "t")).collect();
    if let (Some(a), Some(b)) = (t.first(), t.last()) {
        s.duration_s = Some(b - a);
    }
    if let (Some((w0, v0)), Some((w1, v1))) = (cycles.first(), cycles.last()) {
        let (c0, c1) = (num(v0, "cycle"), num(v1, "cycle"));
        let wall = (*w1 as f64 - *w0 as f64) * 1e-9;
        if let (Some(c0), Some(c1)) = (c0, c1)
            && wall > 0.0
        {
            s.loop_rate_hz = Some((c1 - c0) / wall);
        }
    }
    let success = sorted(cycles.iter().filter_map(|(_, v)| num(v, "success_rate")).collect());
    s.success_rate_min = success.first().copied();
    s.success_rate_median = percentile(&success, 0.5);
    for (_, v) in cycles {
        if let Some(f) = v.get("fault").and_then(Value::as_str)
            && !s.faults.iter().any(|x| x == f)
        {
            s.faults.push(f.to_string());
        }
    }
    if !cycles.is_empty() {
        let n = cycles.len() as f64;
        s.contact_share = Some(cycles.iter().filter(|(_, v)| flag(v, "contact")).count() as f64 / n);
        s.stale_share = Some(cycles.iter().filter(|(_, v)| flag(v, "stale")).count() as f64 / n);
    }
    let force = sorted(
        cycles
            .iter()
            .filter_map(|(_, v)| {
                let f = v.get("o_f_tared")?.as_array()?;
                let c: Vec<f64> = f.iter().take(3).filter_map(Value::as_f64).collect();
                (c.len() == 3).then(|| c.iter().map(|x| x * x).sum::<f64>().sqrt())
            })
            .collect(),
    );
    s.force_median_n = percentile(&force, 0.5);
    s.force_p99_n = percentile(&force, 0.99);
    s.force_max_n = force.last().copied();
    if let (Some(d), false) = (s.duration_s, meas.is_empty())
        && d > 0.0
    {
        s.stream_rate_hz = Some(meas.len() as f64 / d);
    }
    // Robot time = wall seconds + offset, the offset the median over the cycle records.
    let offset = sorted(cycles.iter().filter_map(|(w, v)| Some(num(v, "t")? - *w as f64 * 1e-9)).collect());
    if let Some(off) = percentile(&offset, 0.5) {
        let lat =
            sorted(meas.iter().filter_map(|(w, v)| Some(*w as f64 * 1e-9 + off - num(v, "t")?)).collect());
        s.latency_median_s = percentile(&lat, 0.5);
        s.latency_p99_s = percentile(&lat, 0.99);
    }
    for (_, v) in events {
        let msg = v.get("message").and_then(Value::as_str).unwrap_or("");
        match v.get("level").and_then(Value::as_str) {
            Some("error") => s.events_error += 1,
            Some("warn") => s.events_warn += 1,
            _ => s.events_info += 1,
        }
        if msg.starts_with("run ended") || msg.starts_with("run failed") {
            s.outcome = Some(msg.to_string());
        }
        let loss = [
            "measurement(s) dropped by the loop",
            "not handed to the loop",
            "frames of the new size are refused",
            "records dropped (writer behind)",
            "frame images not logged",
        ];
        if loss.iter().any(|k| msg.contains(k)) {
            s.losses.push(msg.to_string());
        }
    }
    s
}

impl Summary {
    /// The summary as an aligned two-column table.
    #[must_use]
    pub fn table(&self) -> String {
        let f = |v: Option<f64>, unit: &str, digits: usize| {
            v.map_or("-".to_string(), |x| format!("{x:.digits$}{unit}"))
        };
        let pct = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:.1} %", 100.0 * x));
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:.1} ms", 1e3 * x));
        let mut rows: Vec<(&str, String)> = vec![
            ("cycle records", self.records.to_string()),
            ("duration (robot)", f(self.duration_s, " s", 3)),
            ("loop rate (wall)", f(self.loop_rate_hz, " Hz", 0)),
            (
                "success rate min / median",
                format!("{} / {}", f(self.success_rate_min, "", 3), f(self.success_rate_median, "", 3)),
            ),
            ("faults", if self.faults.is_empty() { "none".into() } else { self.faults.join(", ") }),
            ("time in contact", pct(self.contact_share)),
            ("time stale", pct(self.stale_share)),
            (
                "force median / p99 / max",
                format!(
                    "{} / {} / {}",
                    f(self.force_median_n, "", 2),
                    f(self.force_p99_n, "", 2),
                    f(self.force_max_n, " N", 2)
                ),
            ),
            ("measurements", self.measurements.to_string()),
            ("frame images", self.frames.to_string()),
            ("input records (replay)", self.input_records.to_string()),
            ("stream rate", f(self.stream_rate_hz, " Hz", 2)),
            ("latency median / p99", format!("{} / {}", ms(self.latency_median_s), ms(self.latency_p99_s))),
            (
                "events info / warn / error",
                format!("{} / {} / {}", self.events_info, self.events_warn, self.events_error),
            ),
            ("outcome", self.outcome.clone().unwrap_or_else(|| "- (no end event: cut short?)".into())),
        ];
        for l in &self.losses {
            rows.push(("loss", l.clone()));
        }
        let width = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
        rows.iter().map(|(k, v)| format!("{k:<width$}  {v}\n")).collect()
    }
}

/// What an export wrote.
#[derive(Debug, Default)]
pub struct ExportReport {
    /// One line per file written.
    pub lines: Vec<String>,
    /// The damage the read found (the first report and how many more), if any.
    pub error: Option<String>,
}

/// Exports `file` into CSV files in `dir`.
///
/// # Errors
/// The log cannot be read, or a CSV file cannot be written.
pub fn export(file: &Path, dir: &Path) -> Result<ExportReport, String> {
    let log = read_log(file)?;
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let mut report = ExportReport { error: log.damage_line(), ..ExportReport::default() };
    for (topic, rows) in &log.topics {
        if topic == crate::scene::TOPIC_SCENE {
            // Nested primitives do not flatten into a table; Foxglove shows them.
            report
                .lines
                .push(format!("{topic}: {} messages (3D scene: open the MCAP in Foxglove)", rows.len()));
            continue;
        }
        let name = topic.rsplit('/').next().unwrap_or("topic");
        let path = dir.join(format!("{name}.csv"));
        let text = to_csv(rows)?;
        std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        report.lines.push(format!("{}: {} rows ({topic})", path.display(), rows.len()));
    }
    Ok(report)
}

/// Rows of JSON objects as CSV text with the union of their flattened columns (the csv crate:
/// `\n` line ends, a field quoted only when it holds a comma, a quote or a line break).
///
/// # Errors
/// The CSV writer fails (it writes to memory, so only on a bug here).
pub fn to_csv(rows: &[(u64, Value)]) -> Result<String, String> {
    let flat: Vec<BTreeMap<String, String>> = rows
        .iter()
        .map(|(_, v)| {
            let mut m = BTreeMap::new();
            flatten("", v, &mut m);
            m
        })
        .collect();
    let mut cols: Vec<String> = Vec::new();
    for m in &flat {
        for k in m.keys() {
            if !cols.contains(k) {
                cols.push(k.clone());
            }
        }
    }
    // Leading columns in a fixed order, then the rest as first seen (sorted by key within a row).
    let lead = ["cycle", "t", "seq"];
    cols.sort_by_key(|c| lead.iter().position(|l| l == c).unwrap_or(lead.len()));
    let mut w = csv::Writer::from_writer(Vec::new());
    let csv_err = |e: csv::Error| format!("csv: {e}");
    w.write_record(std::iter::once("log_time_ns").chain(cols.iter().map(String::as_str))).map_err(csv_err)?;
    for ((t, _), m) in rows.iter().zip(&flat) {
        let t = t.to_string();
        let fields = cols.iter().map(|c| m.get(c).map_or("", String::as_str));
        w.write_record(std::iter::once(t.as_str()).chain(fields)).map_err(csv_err)?;
    }
    let bytes = w.into_inner().map_err(|e| format!("csv: {}", e.error()))?;
    String::from_utf8(bytes).map_err(|e| format!("csv: {e}"))
}

fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, String>) {
    match v {
        Value::Null => {}
        Value::Bool(b) => {
            out.insert(prefix.to_string(), if *b { "1" } else { "0" }.to_string());
        }
        Value::Number(n) => {
            out.insert(prefix.to_string(), n.to_string());
        }
        Value::String(s) => {
            out.insert(prefix.to_string(), s.clone());
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}_{i}"), x, out);
            }
        }
        Value::Object(o) => {
            for (k, x) in o {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, x, out);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn nested_values_flatten_and_missing_ones_stay_empty() {
        let rows = vec![
            (1, json!({"t": 0.5, "seq": 1, "contact": true, "loc": {"theta": 0.1}})),
            (2, json!({"t": 0.6, "seq": 2, "contact": false, "loc": null, "v": [1, 2]})),
        ];
        let csv = to_csv(&rows).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "log_time_ns,t,seq,contact,loc.theta,v_0,v_1");
        assert_eq!(lines[1], "1,0.5,1,1,0.1,,");
        assert_eq!(lines[2], "2,0.6,2,0,,1,2");
        assert!(csv.ends_with("2,0.6,2,0,,1,2\n"));
    }

    #[test]
    fn a_text_value_with_a_comma_or_quote_is_quoted_and_its_quotes_doubled() {
        let rows =
            vec![(7, json!({"t": 1.0, "reason": "a,\"b\""})), (8, json!({"t": 2.0, "reason": "plain"}))];
        let csv = to_csv(&rows).unwrap();
        assert_eq!(csv, "log_time_ns,t,reason\n7,1.0,\"a,\"\"b\"\"\"\n8,2.0,plain\n");
    }
}
