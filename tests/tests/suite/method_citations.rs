//! The code cites `docs/method.md` by section (`method.md §3`), by range (`§§2–6`), by equation
//! label (`L1–L4`) and by a named paragraph (`§3 "Numerics"`): every such citation in the
//! workspace's sources names something `docs/method.md` has, every equation the page states is
//! implemented in a core file that cites it, and every core file the page names exists.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf()
}

fn method_md() -> String {
    std::fs::read_to_string(workspace().join("docs/method.md")).expect("docs/method.md exists")
}

/// Every `.rs` and `.md` file of the workspace's crates and docs (not `target/`).
fn sources() -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut dirs = vec![workspace()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).expect("readable directory") {
            let path = entry.expect("directory entry").path();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if path.is_dir() {
                if !name.starts_with('.') && name != "target" && name != "fixtures" {
                    dirs.push(path);
                }
            } else if name.ends_with(".rs") || name.ends_with(".md") || name.ends_with(".py") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// The numbered sections of the page: `## 3. Title` gives 3, with the section's text.
fn sections(page: &str) -> Vec<(u32, String)> {
    let mut out: Vec<(u32, String)> = Vec::new();
    for line in page.lines() {
        if let Some(rest) = line.strip_prefix("## ")
            && let Some((n, _)) = rest.split_once(". ")
            && let Ok(n) = n.parse()
        {
            out.push((n, String::new()));
            continue;
        }
        if let Some(last) = out.last_mut() {
            last.1.push_str(line);
            last.1.push('\n');
        }
    }
    out
}

/// Equation labels the page defines: a `(X12)` at the end of a line inside a text block.
fn defined_labels(page: &str) -> BTreeSet<String> {
    page.lines()
        .filter_map(|l| {
            let l = l.trim_end();
            let open = l.rfind('(')?;
            let label = l.get(open + 1..l.len().checked_sub(1)?)?;
            (l.ends_with(')') && is_label(label)).then(|| label.to_string())
        })
        .collect()
}

fn is_label(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some('G' | 'P' | 'L' | 'S' | 'C'))
        && !c.as_str().is_empty()
        && c.as_str().chars().all(|d| d.is_ascii_digit())
}

/// A citation: the text after `method.md` up to the end of the clause.
#[derive(Debug)]
struct Citation {
    file: PathBuf,
    line: usize,
    text: String,
}

fn citations() -> Vec<Citation> {
    let mut out = Vec::new();
    for file in sources() {
        let Ok(text) = std::fs::read_to_string(&file) else { continue };
        for (i, line) in text.lines().enumerate() {
            let mut rest = line;
            while let Some(at) = rest.find("method.md") {
                let after = &rest[at + "method.md".len()..];
                let end = after.find([')', ';', '(']).unwrap_or(after.len());
                out.push(Citation { file: file.clone(), line: i + 1, text: after[..end].to_string() });
                rest = after;
            }
        }
    }
    out
}

/// The section numbers a citation names: `§3`, `§§2–6` (2 to 6), `§5, §6`.
fn cited_sections(text: &str) -> Vec<u32> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find('§') {
        let after = rest[at..].trim_start_matches('§');
        let digits: String = after.chars().take_while(char::is_ascii_digit).collect();
        let Ok(first) = digits.parse::<u32>() else {
            rest = after;
            continue;
        };
        let tail = &after[digits.len()..];
        let range_end = tail
            .strip_prefix('–')
            .or_else(|| tail.strip_prefix('-'))
            .map(|t| t.chars().take_while(char::is_ascii_digit).collect::<String>())
            .and_then(|d| d.parse::<u32>().ok());
        match range_end {
            Some(last) if rest[at..].starts_with("§§") => out.extend(first..=last),
            _ => out.push(first),
        }
        rest = tail;
    }
    out
}

/// The equation labels a citation names: `L4`, `C1–C8` (C1 to C8), `G2`.
fn cited_labels(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let words: Vec<&str> =
        text.split(|c: char| !(c.is_ascii_alphanumeric() || c == '–')).filter(|w| !w.is_empty()).collect();
    for w in words {
        let (a, b) = w.split_once('–').unwrap_or((w, ""));
        if !is_label(a) {
            continue;
        }
        if is_label(b) && a[..1] == b[..1] {
            let lo: u32 = a[1..].parse().expect("digits");
            let hi: u32 = b[1..].parse().expect("digits");
            out.extend((lo..=hi).map(|n| format!("{}{n}", &a[..1])));
        } else {
            out.push(a.to_string());
        }
    }
    out
}

/// Quoted paragraph names of a citation, right after its section: `§3 "Numerics"`.
fn cited_names(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (i, _) in text.match_indices('§') {
        let after = text[i..].trim_start_matches('§');
        let digits = after.chars().take_while(char::is_ascii_digit).count();
        if let Some(quoted) = after[digits..].strip_prefix(" \"")
            && let Some((name, _)) = quoted.split_once('"')
        {
            out.push(name.to_string());
        }
    }
    out
}

#[test]
fn every_section_label_and_named_paragraph_cited_in_the_sources_exists_in_method_md() {
    let page = method_md();
    let secs = sections(&page);
    let labels = defined_labels(&page);
    let cites = citations();
    assert!(cites.len() > 30, "the sources cite method.md often; found {}", cites.len());
    let mut bad = Vec::new();
    let mut checked = 0;
    for c in &cites {
        let where_ = format!("{}:{}: method.md{}", c.file.display(), c.line, c.text);
        let nums = cited_sections(&c.text);
        for n in &nums {
            checked += 1;
            if !secs.iter().any(|(s, _)| s == n) {
                bad.push(format!("{where_}  (no section {n})"));
            }
        }
        for l in cited_labels(&c.text) {
            checked += 1;
            if !labels.contains(&l) {
                bad.push(format!("{where_}  (no equation {l})"));
            }
        }
        for name in cited_names(&c.text) {
            checked += 1;
            let in_section = nums
                .iter()
                .any(|n| secs.iter().any(|(s, body)| s == n && body.contains(&format!("**{name}.**"))));
            if !in_section {
                bad.push(format!("{where_}  (no paragraph \"{name}\" in the cited section)"));
            }
        }
    }
    assert!(checked > 40, "only {checked} references were checked: the parser lost citations");
    assert!(bad.is_empty(), "citations of method.md that it does not have:\n{}", bad.join("\n"));
}

#[test]
fn every_equation_of_method_md_is_cited_by_a_core_file_and_every_core_file_it_names_exists() {
    let page = method_md();
    let labels = defined_labels(&page);
    let expected: BTreeSet<String> = [("G", 3), ("P", 2), ("L", 5), ("S", 2), ("C", 8)]
        .iter()
        .flat_map(|&(k, n)| (1..=n).map(move |i| format!("{k}{i}")))
        .collect();
    assert_eq!(labels, expected, "the equations method.md defines");

    let core_cited: BTreeSet<String> = citations()
        .iter()
        .filter(|c| c.file.starts_with(workspace().join("core/src")))
        .flat_map(|c| cited_labels(&c.text))
        .collect();
    // A module header cites a range (`C1–C8`) or a list; a label it states in its own text
    // block counts too (`(G3)` in geometry.rs).
    let core_text: String = sources()
        .iter()
        .filter(|p| p.starts_with(workspace().join("core/src")))
        .map(|p| std::fs::read_to_string(p).expect("readable"))
        .collect();
    let missing: Vec<&String> = labels
        .iter()
        .filter(|l| !core_cited.contains(*l) && !core_text.contains(&format!("({l})")))
        .collect();
    assert!(missing.is_empty(), "equations no core file cites or states: {missing:?}");

    let mut named = 0;
    for word in page.split('`') {
        if word.starts_with("core/") && (word.ends_with(".rs") || !word.contains('.')) {
            named += 1;
            assert!(workspace().join(word).exists(), "method.md names {word}, which does not exist");
        }
    }
    assert!(named >= 10, "method.md names the core file of each stage; found {named}");
}

#[test]
fn the_citation_parser_reads_ranges_lists_and_names() {
    assert_eq!(cited_sections(" §§2–6"), vec![2, 3, 4, 5, 6]);
    assert_eq!(cited_sections(" §2 P1–P2, §3 L1–L5"), vec![2, 3]);
    assert_eq!(cited_sections(": defaults of §§2–6"), vec![2, 3, 4, 5, 6]);
    assert_eq!(cited_labels(" §3, L1–L4"), vec!["L1", "L2", "L3", "L4"]);
    assert_eq!(cited_labels(" §5, C1–C8, and G2"), ["C1", "C2", "C3", "C4", "C5", "C6", "C7", "C8", "G2"]);
    assert_eq!(cited_names(" §3 \"Numerics\""), vec!["Numerics"]);
    assert!(cited_names(" exists\"").is_empty());
    assert!(!is_label("CI") && !is_label("C") && is_label("C12"));
}
