//! `contactus log export FILE --csv DIR`: an MCAP run log to one CSV file per topic.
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
out/event.csv (one row per message, nested values flattened, log_time_ns first).";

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
}

/// Runs `contactus log`.
pub fn run(args: &LogArgs) -> ExitCode {
    match &args.command {
        LogCommand::Export { file, csv } => match export(file, csv) {
            Ok(report) => {
                for line in &report.lines {
                    println!("{line}");
                }
                if let Some(e) = report.error {
                    eprintln!("warning: {}: reading stopped early: {e}", file.display());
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

/// What an export wrote.
#[derive(Debug, Default)]
pub struct ExportReport {
    /// One line per file written.
    pub lines: Vec<String>,
    /// Read error that ended the scan early.
    pub error: Option<String>,
}

/// Exports `file` into CSV files in `dir`.
///
/// # Errors
/// The log cannot be read, or a CSV file cannot be written.
pub fn export(file: &Path, dir: &Path) -> Result<ExportReport, String> {
    let log = read_log(file)?;
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let mut report = ExportReport { error: log.error, ..ExportReport::default() };
    for (topic, rows) in &log.topics {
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
