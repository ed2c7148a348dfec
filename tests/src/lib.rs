//! contactus-tests: the workspace's cross-crate and end-to-end tests live in `tests/tests/`;
//! this library only holds what they share. The binary they run is `contactus-under-test`,
//! the `contactus` command line (`contactus::main`) under another file name.
#![forbid(unsafe_code)]

use std::path::PathBuf;

/// The repository root.
#[must_use]
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A CSV file written by `contactus log export`, by column name.
#[derive(Debug, Default)]
pub struct Csv {
    cols: std::collections::HashMap<String, usize>,
    /// The rows, as text fields.
    pub rows: Vec<Vec<String>>,
}

impl Csv {
    /// Reads `path` (an unreadable file reads as empty).
    #[must_use]
    pub fn read(path: &std::path::Path) -> Csv {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let mut lines = text.lines();
        let cols =
            lines.next().unwrap_or("").split(',').enumerate().map(|(i, c)| (c.to_string(), i)).collect();
        // Event messages may be quoted and contain commas.
        let rows = lines.map(split_csv).collect();
        Csv { cols, rows }
    }

    /// True when the file has the column.
    #[must_use]
    pub fn has(&self, name: &str) -> bool {
        self.cols.contains_key(name)
    }

    /// A column's fields (empty strings past a short row).
    ///
    /// # Panics
    /// If there is no such column.
    #[must_use]
    pub fn col(&self, name: &str) -> Vec<&str> {
        let i = *self.cols.get(name).unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r.get(i).map_or("", String::as_str)).collect()
    }

    /// A column as numbers (NaN where a field does not parse).
    #[must_use]
    pub fn f64s(&self, name: &str) -> Vec<f64> {
        self.col(name).iter().map(|v| v.parse().unwrap_or(f64::NAN)).collect()
    }

    /// A column of `0`/`1` as booleans.
    #[must_use]
    pub fn bools(&self, name: &str) -> Vec<bool> {
        self.col(name).iter().map(|v| *v == "1").collect()
    }
}

/// Splits one CSV line (RFC 4180 quoting).
#[must_use]
pub fn split_csv(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut q) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, q) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => q = !q,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}
