//! The README's examples against the real command line: every `contactus ...` (or
//! `cargo run --release -- ...`) command it shows exists, every flag it shows for a command is
//! one that command accepts, and the `frame --json` example has exactly the keys the command
//! prints.

use std::collections::BTreeSet;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");

fn readme() -> String {
    std::fs::read_to_string(contactus_tests::root().join("README.md")).expect("README.md")
}

fn help(path: &[&str]) -> String {
    let o = Command::new(BIN).args(path).arg("--help").output().expect("run contactus");
    assert!(
        o.status.success(),
        "`contactus {} --help` failed: {}",
        path.join(" "),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Subcommand names listed in a help text's `Commands:` section.
fn commands(help: &str) -> BTreeSet<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect()
}

/// Every command shown in the README's code (shell blocks and code spans): the words after
/// `contactus ` or `cargo run --release -- ` up to the end of the line (continued with `\`),
/// the code span or a `#` comment. Prose ("contactus is …") is not code and is not read.
fn shown_commands(text: &str) -> Vec<String> {
    let joined = text.replace("\\\n", " ");
    let mut out = Vec::new();
    // Inside a fenced block: `Some(true)` for shell commands, `Some(false)` for output.
    let mut fence: Option<bool> = None;
    for line in joined.lines() {
        if let Some(info) = line.trim_start().strip_prefix("```") {
            fence = match fence {
                Some(_) => None,
                None => Some(matches!(info.trim(), "" | "sh" | "bash" | "console" | "shell")),
            };
            continue;
        }
        if fence == Some(false) {
            continue;
        }
        let fenced = fence == Some(true);
        let code: Vec<&str> = if fenced { vec![line] } else { line.split('`').skip(1).step_by(2).collect() };
        for span in code {
            for marker in ["cargo run --release -- ", "contactus "] {
                let mut rest = span;
                while let Some(i) = rest.find(marker) {
                    let after = &rest[i + marker.len()..];
                    let starts_a_word = i == 0 || rest[..i].ends_with([' ', '$', '(']);
                    if starts_a_word {
                        let end = after.find(" #").unwrap_or(after.len());
                        out.push(after[..end].trim().to_string());
                    }
                    rest = after;
                }
            }
        }
    }
    out
}

#[test]
fn every_command_and_flag_the_readme_shows_exists() {
    let top = commands(&help(&[]));
    assert!(top.contains("run") && top.contains("demo"), "{top:?}");
    let shown = shown_commands(&readme());
    let named: BTreeSet<String> =
        shown.iter().filter_map(|c| c.split_whitespace().next()).map(str::to_string).collect();
    let untold: Vec<&String> = top.iter().filter(|c| !named.contains(*c)).collect();
    assert!(untold.is_empty(), "subcommands the README never shows: {untold:?}");
    let mut checked = 0;
    for cmd in shown {
        let words: Vec<&str> = cmd.split_whitespace().collect();
        let Some(first) = words.first() else { continue };
        assert!(
            top.contains(*first) || first.starts_with('-'),
            "the README shows `contactus {cmd}`, and `{first}` is not a subcommand (known: {top:?})"
        );
        if first.starts_with('-') {
            continue; // a top-level flag (`contactus --version`)
        }
        let mut path = vec![*first];
        let sub = commands(&help(&path));
        if let Some(second) = words.get(1)
            && sub.contains(*second)
        {
            path.push(second);
        }
        let h = help(&path);
        for w in &words {
            let flag: String = w
                .trim_start_matches('[')
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            if flag.starts_with("--") && flag.len() > 2 {
                assert!(
                    h.contains(&flag),
                    "the README shows `contactus {}` with {flag}, which it does not accept",
                    path.join(" ")
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 15, "only {checked} flags found in the README's commands");
}

#[test]
fn the_frame_json_example_has_the_keys_the_command_prints() {
    let text = readme();
    let example = text
        .lines()
        .find(|l| l.trim_start().starts_with("{\"file\""))
        .expect("a frame --json example line in the README");
    let example: serde_json::Value =
        serde_json::from_str(example.trim()).expect("the README's example is JSON");
    let frame = contactus_tests::root().join("fixtures/sim-rolling/frames/frame_000.pgm");
    let o = Command::new(BIN).args(["frame", "--json"]).arg(&frame).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let got: serde_json::Value =
        serde_json::from_slice(o.stdout.split(|b| *b == b'\n').next().unwrap()).unwrap();
    let keys = |v: &serde_json::Value| {
        v.as_object().map(|o| o.keys().cloned().collect::<BTreeSet<_>>()).unwrap_or_default()
    };
    assert_eq!(keys(&example), keys(&got), "README example vs `contactus frame --json`");
}
