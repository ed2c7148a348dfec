//! The simulator's modules form no import circle: every `crate::module` a module's code names
//! (doc comments aside) is an edge, and the graph has no cycle. A circle (two pixel models
//! reaching into each other) makes neither readable on its own.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)] // test code: a failure panics

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Module name -> the crate modules its code names.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut g = BTreeMap::new();
    for entry in std::fs::read_dir(&src).expect("sim/src") {
        let path = entry.expect("entry").path();
        let Some(name) = path.file_stem().and_then(|s| s.to_str()).map(str::to_string) else { continue };
        if name == "lib" || path.extension().and_then(|e| e.to_str()) != Some("rs") {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("module source");
        let mut deps = BTreeSet::new();
        for line in text.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for (i, _) in line.match_indices("crate::") {
                let dep: String =
                    line[i + 7..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                if !dep.is_empty() && dep != name {
                    deps.insert(dep);
                }
            }
            if let Some(rest) = line.trim_start().strip_prefix("use crate::{") {
                for part in rest.split([',', '}']) {
                    let dep: String =
                        part.trim().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                    if !dep.is_empty() && dep != name {
                        deps.insert(dep);
                    }
                }
            }
        }
        g.insert(name, deps);
    }
    g
}

/// A cycle through `start`, if there is one (depth-first search).
fn cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        g: &BTreeMap<String, BTreeSet<String>>,
        n: &str,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|p| p == n) {
            let mut c = path[at..].to_vec();
            c.push(n.to_string());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        path.push(n.to_string());
        for d in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(g, d, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    g.keys().find_map(|k| visit(g, k, &mut Vec::new(), &mut done))
}

#[test]
fn the_simulators_modules_import_each_other_without_a_circle() {
    let g = graph();
    assert!(g.len() >= 8, "the simulator's modules: {:?}", g.keys().collect::<Vec<_>>());
    assert!(g["bmode"].contains("raster") && g["bmode_physics"].contains("raster"), "{g:?}");
    assert_eq!(cycle(&g), None, "an import circle among sim/src modules");
}

#[test]
fn the_cycle_search_finds_a_circle_when_there_is_one() {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.insert("a".into(), ["b".to_string()].into());
    g.insert("b".into(), ["c".to_string()].into());
    g.insert("c".into(), ["a".to_string()].into());
    assert_eq!(cycle(&g).map(|c| c.len()), Some(4));
    g.get_mut("c").unwrap().clear();
    assert_eq!(cycle(&g), None);
}
