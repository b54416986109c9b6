//! The library's imports point one way. Read from the source: every module's references
//! to other modules (`crate::a::b`, `super::x`), as edges between the sibling modules
//! that contain the two ends. Then:
//!
//! - among the siblings of every level (the top level, `sim`, `sim::rules`, `gpu`,
//!   `learn`, …) the references form no cycle;
//! - `sim` refers to nothing outside `sim`, and writes no WGSL (no identifier of its
//!   code mentions it);
//! - nothing in the library refers to the command line, which is the binary's alone.
//!
//! Unit-test modules are left out: a test may use any module.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

type ModPath = Vec<String>;

/// Every library module, by path (`sim::rules::observe`), with its code (comments removed).
fn modules() -> BTreeMap<ModPath, String> {
    fn walk(dir: &Path, prefix: &[String], out: &mut BTreeMap<ModPath, String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_stem().unwrap().to_str().unwrap().to_string();
            if path.is_dir() {
                if !(prefix.is_empty() && name == "cli") {
                    let mut p = prefix.to_vec();
                    p.push(name);
                    walk(&path, &p, out);
                }
            } else if path.extension().is_some_and(|e| e == "rs") {
                let mut p = prefix.to_vec();
                match name.as_str() {
                    "mod" | "lib" => {}
                    "main" if prefix.is_empty() => continue,
                    _ => p.push(name),
                }
                out.insert(p, code(&std::fs::read_to_string(&path).unwrap()));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"), &[], &mut out);
    out
}

/// The text without `//` comments (doc comments included; `://` is kept for URLs) and
/// without its unit tests (a `#[cfg(test)] mod`, at the end of a file by convention),
/// which may use anything.
fn code(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod ") {
        Some(i) => &text[..i],
        None => text,
    };
    text.lines()
        .map(|l| {
            let mut cut = l.len();
            let mut from = 0;
            while let Some(i) = l[from..].find("//") {
                let at = from + i;
                if at == 0 || l.as_bytes()[at - 1] != b':' {
                    cut = at;
                    break;
                }
                from = at + 2;
            }
            &l[..cut]
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn ident_at(s: &str) -> &str {
    let end = s.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(s.len());
    &s[..end]
}

/// The modules a module's code refers to, as absolute paths trimmed to known modules.
fn references(me: &ModPath, code: &str, known: &BTreeSet<ModPath>) -> BTreeSet<ModPath> {
    let mut out = BTreeSet::new();
    let parent: ModPath = me.iter().take(me.len().saturating_sub(1)).cloned().collect();
    for (anchor, base) in [("crate::", vec![]), ("super::", parent)] {
        let mut rest = code;
        while let Some(i) = rest.find(anchor) {
            rest = &rest[i + anchor.len()..];
            let mut path = base.clone();
            let mut s = rest;
            loop {
                let id = ident_at(s);
                if id.is_empty() {
                    // `a::{x, y::z}`: each item that is itself a module counts.
                    if let Some(inner) = s.strip_prefix('{') {
                        let items = &inner[..inner.find('}').unwrap_or(inner.len())];
                        for item in items.split(',') {
                            let mut p = path.clone();
                            p.push(ident_at(item.trim()).to_string());
                            if known.contains(&p) {
                                out.insert(p);
                            }
                        }
                    }
                    break;
                }
                let mut p = path.clone();
                p.push(id.to_string());
                if !known.contains(&p) {
                    break;
                }
                path = p;
                s = &s[id.len()..];
                match s.strip_prefix("::") {
                    Some(t) => s = t,
                    None => break,
                }
            }
            out.insert(path);
        }
    }
    out
}

/// Edges between siblings: from the child of the common ancestor that holds `from` to
/// the one that holds `to`, keyed by that ancestor. A module referring to its own
/// ancestors or descendants adds none.
fn sibling_edges(graph: &BTreeMap<ModPath, BTreeSet<ModPath>>) -> BTreeMap<ModPath, BTreeSet<(String, String)>> {
    let mut levels: BTreeMap<ModPath, BTreeSet<(String, String)>> = BTreeMap::new();
    for (from, tos) in graph {
        for to in tos {
            let c = from.iter().zip(to).take_while(|(a, b)| a == b).count();
            if c < from.len() && c < to.len() {
                levels.entry(from[..c].to_vec()).or_default().insert((from[c].clone(), to[c].clone()));
            }
        }
    }
    levels
}

/// A cycle among `edges`, as the list of its nodes, if there is one.
fn find_cycle(edges: &BTreeSet<(String, String)>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        edges: &BTreeSet<(String, String)>,
        stack: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> bool {
        if let Some(i) = stack.iter().position(|s| s == n) {
            stack.drain(..i);
            return true;
        }
        if done.contains(n) {
            return false;
        }
        stack.push(n.to_string());
        for (_, to) in edges.iter().filter(|(f, _)| f == n) {
            if visit(to, edges, stack, done) {
                return true;
            }
        }
        stack.pop();
        done.insert(n.to_string());
        false
    }
    let mut done = BTreeSet::new();
    for (from, _) in edges {
        let mut stack = vec![];
        if visit(from, edges, &mut stack, &mut done) {
            return Some(stack);
        }
    }
    None
}

#[test]
fn imports_point_one_way() {
    let mods = modules();
    let known: BTreeSet<ModPath> = mods.keys().cloned().collect();
    assert!(known.len() > 40, "found only {} modules: is this the source tree?", known.len());
    let graph: BTreeMap<ModPath, BTreeSet<ModPath>> =
        mods.iter().map(|(m, code)| (m.clone(), references(m, code, &known))).collect();
    let levels = sibling_edges(&graph);
    let circles: Vec<String> = levels
        .iter()
        .filter_map(|(level, edges)| {
            find_cycle(edges).map(|c| format!("under `{}`: {} → {}", level.join("::"), c.join(" → "), c[0]))
        })
        .collect();
    assert!(circles.is_empty(), "modules import each other in a circle: {}", circles.join("; "));
    let top = &levels[&vec![]];
    for (from, to) in top {
        assert!(from != "sim", "sim refers to {to}: the factory must know nothing of the layers built on it");
    }
    for must in [("gpu", "sim"), ("env", "gpu"), ("learn", "env")] {
        assert!(top.contains(&(must.0.into(), must.1.into())), "the reader misses {} → {}: {top:?}", must.0, must.1);
    }
    for (m, code) in &mods {
        assert!(!code.contains("cli::"), "{} refers to the command line", m.join("::"));
        if m.first().is_some_and(|f| f == "sim") {
            let lower = code.to_lowercase();
            assert!(!lower.contains("wgsl"), "{} mentions WGSL in its code", m.join("::"));
        }
    }
}

#[test]
fn the_reader_sees_a_planted_cycle() {
    let edges: BTreeSet<(String, String)> =
        [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")].iter().map(|(x, y)| (x.to_string(), y.to_string())).collect();
    let cycle = find_cycle(&edges).expect("a → b → c → a");
    assert_eq!(cycle.len(), 3, "{cycle:?}");
    let known: BTreeSet<ModPath> = [vec!["sim".to_string()], vec!["sim".into(), "rules".into()]].into_iter().collect();
    let refs = references(&vec!["gpu".into()], "use crate::sim::rules::{self, Access};", &known);
    assert!(refs.contains(&vec!["sim".to_string(), "rules".to_string()]), "{refs:?}");
}
