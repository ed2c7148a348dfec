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
        LogCommand::Summary { file, json } => match summarize_file(file) {
            Ok((s, damage)) => {
                if *json {
                    println!("{}", serde_json::to_string_pretty(&s).unwrap_or_default());
                } else {
                    print!("{}", s.table());
                }
                if let Some(e) = crate::telemetry::damage_line(&damage) {
                    eprintln!(
                        "warning: {}: reading stopped early or skipped a damaged part: {e} (the summary covers what was read)",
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
                        "warning: {}: reading stopped early or skipped a damaged part: {e}",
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
    let mut b = SummaryBuilder::default();
    for (topic, rows) in &log.topics {
        for (w, v) in rows {
            b.message(topic, *w, v);
        }
    }
    b.frames = log.frames;
    b.inputs = log.inputs.len();
    b.finish()
}

/// Summarises the log at `path` in one bounded pass (the messages are not kept: only the
/// numbers the summary sorts, a few per cycle record); the damage the read found comes back
/// with it.
///
/// # Errors
/// The file cannot be read or is not MCAP at all.
pub fn summarize_file(path: &Path) -> Result<(Summary, Vec<crate::log_read::Damage>), String> {
    use crate::log_decode::{Decoded, decode};
    use crate::log_read::Item;
    let mut b = SummaryBuilder::default();
    let mut damage = Vec::new();
    for item in crate::telemetry::walk_log(path)? {
        match item {
            Item::Message(m) => match decode(&m) {
                Decoded::Frame => b.frames += 1,
                Decoded::Input(_) => b.inputs += 1,
                Decoded::Json(v) => b.message(&m.topic, m.publish_time, &v),
                Decoded::Undecodable(_) => {}
            },
            Item::Metadata(..) => {}
            Item::Damage(d) => damage.push(d),
        }
    }
    Ok((b.finish(), damage))
}

/// What the summary keeps of each message: a few numbers per cycle record and measurement.
#[derive(Default)]
struct SummaryBuilder {
    records: usize,
    /// (log time, cycle counter) of the first and last cycle records.
    first: Option<(u64, Option<f64>)>,
    last: Option<(u64, Option<f64>)>,
    t_first: Option<f64>,
    t_last: Option<f64>,
    success: Vec<f64>,
    faults: Vec<String>,
    contact: usize,
    stale: usize,
    force: Vec<f64>,
    /// Robot time minus wall seconds, per cycle record.
    offset: Vec<f64>,
    /// (wall seconds of the hand-off, acquisition time) per measurement.
    meas: Vec<(f64, f64)>,
    measurements: usize,
    frames: usize,
    inputs: usize,
    events: [usize; 3],
    outcome: Option<String>,
    losses: Vec<String>,
}

/// Most loss events a summary lists (a flood of them is counted, not listed).
const LOSSES_MAX: usize = 100;

impl SummaryBuilder {
    fn message(&mut self, topic: &str, w: u64, v: &Value) {
        let num = |k: &str| v.get(k).and_then(Value::as_f64);
        let flag = |k: &str| v.get(k).and_then(Value::as_bool).unwrap_or(false);
        match topic {
            crate::telemetry::TOPIC_CYCLE => {
                self.records += 1;
                let c = num("cycle");
                if self.first.is_none() {
                    self.first = Some((w, c));
                }
                self.last = Some((w, c));
                if let Some(t) = num("t") {
                    self.t_first.get_or_insert(t);
                    self.t_last = Some(t);
                    self.offset.push(t - w as f64 * 1e-9);
                }
                if let Some(x) = num("success_rate") {
                    self.success.push(x);
                }
                if let Some(f) = v.get("fault").and_then(Value::as_str)
                    && !self.faults.iter().any(|x| x == f)
                {
                    self.faults.push(f.to_string());
                }
                self.contact += usize::from(flag("contact"));
                self.stale += usize::from(flag("stale"));
                if let Some(f) = v.get("o_f_tared").and_then(Value::as_array) {
                    let c: Vec<f64> = f.iter().take(3).filter_map(Value::as_f64).collect();
                    if c.len() == 3 {
                        self.force.push(c.iter().map(|x| x * x).sum::<f64>().sqrt());
                    }
                }
            }
            crate::telemetry::TOPIC_MEASUREMENT => {
                self.measurements += 1;
                if let Some(t) = num("t") {
                    self.meas.push((w as f64 * 1e-9, t));
                }
            }
            crate::telemetry::TOPIC_EVENT => {
                let msg = v.get("message").and_then(Value::as_str).unwrap_or("");
                match v.get("level").and_then(Value::as_str) {
                    Some("error") => self.events[2] += 1,
                    Some("warn") => self.events[1] += 1,
                    _ => self.events[0] += 1,
                }
                if msg.starts_with("run ended") || msg.starts_with("run failed") {
                    self.outcome = Some(msg.to_string());
                }
                let loss = [
                    "measurement(s) dropped by the loop",
                    "not handed to the loop",
                    "frames of the new size are refused",
                    "records dropped (writer behind)",
                    "frame images not logged",
                ];
                if loss.iter().any(|k| msg.contains(k)) && self.losses.len() < LOSSES_MAX {
                    self.losses.push(msg.to_string());
                }
            }
            _ => {}
        }
    }

    fn finish(self) -> Summary {
        let mut s = Summary {
            records: self.records,
            measurements: self.measurements,
            frames: self.frames,
            input_records: self.inputs,
            faults: self.faults,
            outcome: self.outcome,
            losses: self.losses,
            events_info: self.events[0],
            events_warn: self.events[1],
            events_error: self.events[2],
            ..Summary::default()
        };
        if let (Some(a), Some(b)) = (self.t_first, self.t_last) {
            s.duration_s = Some(b - a);
        }
        if let (Some((w0, Some(c0))), Some((w1, Some(c1)))) = (self.first, self.last) {
            let wall = (w1 as f64 - w0 as f64) * 1e-9;
            if wall > 0.0 {
                s.loop_rate_hz = Some((c1 - c0) / wall);
            }
        }
        let success = sorted(self.success);
        s.success_rate_min = success.first().copied();
        s.success_rate_median = percentile(&success, 0.5);
        if self.records > 0 {
            let n = self.records as f64;
            s.contact_share = Some(self.contact as f64 / n);
            s.stale_share = Some(self.stale as f64 / n);
        }
        let force = sorted(self.force);
        s.force_median_n = percentile(&force, 0.5);
        s.force_p99_n = percentile(&force, 0.99);
        s.force_max_n = force.last().copied();
        if let (Some(d), true) = (s.duration_s, self.measurements > 0)
            && d > 0.0
        {
            s.stream_rate_hz = Some(self.measurements as f64 / d);
        }
        // Robot time = wall seconds + offset, the offset the median over the cycle records.
        if let Some(off) = percentile(&sorted(self.offset), 0.5) {
            let lat = sorted(self.meas.iter().map(|(w, t)| w + off - t).collect());
            s.latency_median_s = percentile(&lat, 0.5);
            s.latency_p99_s = percentile(&lat, 0.99);
        }
        s
    }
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

/// Exports `file` into CSV files in `dir`, in two bounded passes over the file (the columns
/// of each topic, then the rows, written as they are read): time and memory linear in the
/// log and independent of it, respectively.
///
/// # Errors
/// The log cannot be read, or a CSV file cannot be written.
pub fn export(file: &Path, dir: &Path) -> Result<ExportReport, String> {
    use crate::log_decode::{Decoded, decode};
    use crate::log_read::Item;
    // Pass 1: every topic's columns, in the order `to_csv` gives them, and its row count.
    let mut tables: BTreeMap<String, (Columns, usize)> = BTreeMap::new();
    let mut damage = Vec::new();
    for item in crate::telemetry::walk_log(file)? {
        match item {
            Item::Message(m) => {
                if let Decoded::Json(v) = decode(&m) {
                    let (cols, n) = tables.entry(m.topic.to_string()).or_default();
                    let mut flat = BTreeMap::new();
                    flatten("", &v, &mut flat);
                    cols.add(flat.keys());
                    *n += 1;
                }
            }
            Item::Metadata(..) => {}
            Item::Damage(d) => damage.push(d),
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let mut report =
        ExportReport { error: crate::telemetry::damage_line(&damage), ..ExportReport::default() };
    // One file per topic, named by the topic's last part unless another topic shares it.
    let names = file_names(tables.keys().map(String::as_str));
    let csv_err = |e: csv::Error| format!("csv: {e}");
    let mut writers: BTreeMap<String, (csv::Writer<std::io::BufWriter<std::fs::File>>, Vec<String>)> =
        BTreeMap::new();
    for (topic, (cols, n)) in &tables {
        if topic == crate::scene::TOPIC_SCENE {
            // Nested primitives do not flatten into a table; Foxglove shows them.
            report.lines.push(format!("{topic}: {n} messages (3D scene: open the MCAP in Foxglove)"));
            continue;
        }
        let path = dir.join(format!("{}.csv", names.get(topic.as_str()).map_or("topic", String::as_str)));
        let f = std::fs::File::create(&path).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        let mut w = csv::Writer::from_writer(std::io::BufWriter::new(f));
        let cols = cols.ordered();
        w.write_record(std::iter::once("log_time_ns").chain(cols.iter().map(String::as_str)))
            .map_err(csv_err)?;
        report.lines.push(format!("{}: {n} rows ({topic})", path.display()));
        writers.insert(topic.clone(), (w, cols));
    }
    // Pass 2: the rows.
    for item in crate::telemetry::walk_log(file)? {
        if let Item::Message(m) = item
            && let Some((w, cols)) = writers.get_mut(&*m.topic)
            && let Decoded::Json(v) = decode(&m)
        {
            let mut flat = BTreeMap::new();
            flatten("", &v, &mut flat);
            let t = m.publish_time.to_string();
            let fields = cols.iter().map(|c| flat.get(c).map_or("", String::as_str));
            w.write_record(std::iter::once(t.as_str()).chain(fields)).map_err(csv_err)?;
        }
    }
    for (_, (mut w, _)) in writers {
        w.flush().map_err(|e| format!("csv: {e}"))?;
    }
    Ok(report)
}

/// A topic's CSV file name: its last part (`/contactus/cycle` -> `cycle`), or, when two topics
/// share a last part, the whole topic with `/` as `_` (`contactus_cycle`), so that no two
/// topics share a file or a column.
fn file_names<'a>(topics: impl Iterator<Item = &'a str> + Clone) -> BTreeMap<&'a str, String> {
    let last = |t: &'a str| t.rsplit('/').next().filter(|s| !s.is_empty()).unwrap_or("topic");
    let mut count: BTreeMap<&str, usize> = BTreeMap::new();
    for t in topics.clone() {
        *count.entry(last(t)).or_default() += 1;
    }
    let clean = |s: &str| -> String {
        s.trim_matches('/')
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' })
            .collect()
    };
    topics
        .map(|t| {
            let name = if count.get(last(t)) == Some(&1) { clean(last(t)) } else { clean(t) };
            (t, if name.is_empty() { "topic".to_string() } else { name })
        })
        .collect()
}

/// The union of flattened columns over rows, in first-seen order (a set beside it, so adding
/// is linear in the keys).
#[derive(Default)]
struct Columns {
    order: Vec<String>,
    seen: std::collections::HashSet<String>,
}

impl Columns {
    fn add<'a>(&mut self, keys: impl Iterator<Item = &'a String>) {
        for k in keys {
            if !self.seen.contains(k) {
                self.seen.insert(k.clone());
                self.order.push(k.clone());
            }
        }
    }

    /// Leading columns in a fixed order, then the rest as first seen (sorted by key within a
    /// row).
    fn ordered(&self) -> Vec<String> {
        let lead = ["cycle", "t", "seq"];
        let mut cols = self.order.clone();
        cols.sort_by_key(|c| lead.iter().position(|l| l == c).unwrap_or(lead.len()));
        cols
    }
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
    let mut columns = Columns::default();
    for m in &flat {
        columns.add(m.keys());
    }
    let cols = columns.ordered();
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
