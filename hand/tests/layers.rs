//! `hand` in layers: the graph of its top-level modules (an edge for every `crate::m` a module's
//! code names, its tests left out) has no cycle, so every module stands on those below it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Every top-level module of `src` and the top-level modules its code names.
fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            if p.extension().is_none_or(|x| x != "rs") {
                continue;
            }
            let rel = p.strip_prefix(src).unwrap();
            let mut parts = rel.components().map(|c| {
                c.as_os_str()
                    .to_string_lossy()
                    .trim_end_matches(".rs")
                    .to_string()
            });
            let first = parts.next().unwrap();
            // A command is a node of its own: `cmd::sim` for cmd/sim.rs or cmd/sim/….
            let top = match (first.as_str(), parts.next()) {
                ("cmd", Some(n)) if n != "mod" => format!("cmd::{n}"),
                _ => first,
            };
            if top == "lib" || top == "main" {
                continue;
            }
            let text = std::fs::read_to_string(&p).unwrap();
            let code = text.split("#[cfg(test)]\nmod tests").next().unwrap();
            let deps = g.entry(top.clone()).or_default();
            let word = |at: usize| -> String {
                code[at..]
                    .chars()
                    .take_while(|c| c.is_ascii_lowercase() || *c == '_' || c.is_ascii_digit())
                    .collect()
            };
            for (i, _) in code.match_indices("crate::") {
                let mut name = word(i + 7);
                if name == "cmd" && code[i + 10..].starts_with("::") {
                    name = format!("cmd::{}", word(i + 12));
                }
                if !name.is_empty() && name != top {
                    deps.insert(name);
                }
            }
            // `use crate::{a, b::c}`
            for (i, _) in code.match_indices("use crate::{") {
                let list = &code[i + 12..i + 12 + code[i + 12..].find('}').unwrap()];
                for item in list.split(',') {
                    let name = item.trim().split("::").next().unwrap().to_string();
                    if !name.is_empty() && name != top {
                        deps.insert(name);
                    }
                }
            }
        }
    }
    let names: BTreeSet<String> = g.keys().cloned().collect();
    for deps in g.values_mut() {
        deps.retain(|d| names.contains(d));
    }
    g
}

/// A cycle of `g`, if it has one (depth-first search with colours).
fn cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        v: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(v.to_string(), 1);
        path.push(v.to_string());
        for w in &g[v] {
            match state.get(w.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = path.iter().position(|p| p == w).unwrap();
                    let mut c = path[at..].to_vec();
                    c.push(w.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(w, g, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(v.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for v in g.keys() {
        if state.get(v.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(v, g, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn the_modules_of_hand_form_no_cycle() {
    let g = graph(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    assert!(g.len() > 20, "{} modules", g.len());
    if let Some(c) = cycle(&g) {
        panic!("a cycle of modules: {}", c.join(" → "));
    }
    // No command imports another, and nothing but `cli` imports a command: `cmd/` is the top.
    let commands: Vec<&String> = g.keys().filter(|m| m.starts_with("cmd::")).collect();
    assert!(commands.len() >= 15, "{} commands in cmd/", commands.len());
    for (m, deps) in &g {
        let named: Vec<&String> = deps.iter().filter(|d| d.starts_with("cmd")).collect();
        assert!(
            named.is_empty() || m == "cli" || m == "cmd",
            "{m} imports {named:?}"
        );
    }
    // The bottom layer stands on nothing of hand's.
    assert!(g["base"].is_empty(), "base uses {:?}", g["base"]);
}

#[test]
fn a_cycle_is_found() {
    let mut g = BTreeMap::new();
    let set = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<BTreeSet<_>>();
    g.insert("a".to_string(), set(&["b"]));
    g.insert("b".to_string(), set(&["c"]));
    g.insert("c".to_string(), set(&["a"]));
    g.insert("d".to_string(), set(&[]));
    assert_eq!(cycle(&g).unwrap().len(), 4);
    g.insert("c".to_string(), set(&["d"]));
    assert!(cycle(&g).is_none());
}
