//! One-way layering inside arcmap-core (issue 8): echoes, arcs, grids and
//! the processors know nothing of scenarios or worlds, and no two modules
//! import each other through a circle. Read from the sources, so that a new
//! `use crate::..` that closes a circle fails here rather than in review.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Each module's `crate::` dependencies, test modules and comments left out.
fn module_graph() -> BTreeMap<String, BTreeSet<String>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut sources = BTreeMap::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if path.extension().is_some_and(|e| e == "rs") && name != "lib" {
            let text = std::fs::read_to_string(&path).unwrap();
            let code = text.split("#[cfg(test)]").next().unwrap_or("").to_string();
            let code: String = code
                .lines()
                .map(|l| l.split("//").next().unwrap_or(""))
                .collect::<Vec<_>>()
                .join("\n");
            sources.insert(name, code);
        }
    }
    let names: BTreeSet<String> = sources.keys().cloned().collect();
    sources
        .iter()
        .map(|(name, code)| {
            let deps = code
                .split("crate::")
                .skip(1)
                .map(|rest| {
                    rest.chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect::<String>()
                })
                .filter(|d| names.contains(d) && d != name)
                .collect();
            (name.clone(), deps)
        })
        .collect()
}

#[test]
fn no_module_reaches_itself() {
    let graph = module_graph();
    for start in graph.keys() {
        let mut stack: Vec<&String> = graph[start].iter().collect();
        let mut seen = BTreeSet::new();
        while let Some(m) = stack.pop() {
            assert_ne!(m, start, "{start} imports itself through a circle");
            if seen.insert(m) {
                stack.extend(graph[m].iter());
            }
        }
    }
}

#[test]
fn echoes_arcs_grids_and_processors_know_no_scenario_or_world() {
    let graph = module_graph();
    let low = [
        "echo", "arc", "grid", "raster", "votes", "map", "vt", "mp", "dm", "atm", "bu", "mapper",
    ];
    for m in low.iter().filter(|m| graph.contains_key(**m)) {
        for high in ["scenario", "world", "metrics", "echolog", "process"] {
            assert!(
                !graph[*m].contains(high),
                "{m} depends on {high}: {:?}",
                graph[*m]
            );
        }
    }
}
