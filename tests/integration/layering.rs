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

/// The string literals of some code (with its comments already removed): plain, byte and
/// raw strings, their text as written. Char literals and lifetimes are stepped over.
fn string_literals(code: &str) -> Vec<&str> {
    let b = code.as_bytes();
    let mut out = vec![];
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'\'' => {
                // '"', '\'' and '\u{..}' are chars; 'a without a closing quote is a lifetime.
                if b.get(i + 1) == Some(&b'\\') {
                    i += 2;
                    while i < b.len() && b[i] != b'\'' {
                        i += 1;
                    }
                } else if b.get(i + 2) == Some(&b'\'') {
                    i += 2;
                }
                i += 1;
            }
            b'r' if (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'))
                && matches!(b.get(i + 1), Some(b'"' | b'#')) =>
            {
                let hashes = b[i + 1..].iter().take_while(|&&c| c == b'#').count();
                if b.get(i + 1 + hashes) != Some(&b'"') {
                    i += 1;
                    continue;
                }
                let start = i + 2 + hashes;
                let close = format!("\"{}", "#".repeat(hashes));
                let end = code[start..].find(&close).map_or(code.len(), |e| start + e);
                out.push(&code[start..end]);
                i = end + close.len();
            }
            b'"' => {
                let start = i + 1;
                i = start;
                while i < b.len() && b[i] != b'"' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
                out.push(&code[start..i.min(code.len())]);
                i += 1;
            }
            _ => i += 1,
        }
    }
    out
}

/// Whether a library string names a command-line flag. A whole `lifters …` command shown
/// to a reader (the report's "how to reproduce") is the one place one may.
fn names_a_flag(literal: &str) -> bool {
    let b = literal.as_bytes();
    let flag = (0..b.len().saturating_sub(2)).any(|i| {
        b[i] == b'-'
            && b[i + 1] == b'-'
            && b[i + 2].is_ascii_lowercase()
            && (i == 0 || !b[i - 1].is_ascii_alphanumeric())
    });
    flag && !literal.contains("lifters ")
}

#[test]
fn the_library_knows_no_command_line() {
    let mut found = vec![];
    for (m, code) in modules() {
        let name = m.join("::");
        if code.contains("clap") {
            found.push(format!("{name} uses clap"));
        }
        for literal in string_literals(&code).into_iter().filter(|l| names_a_flag(l)) {
            found.push(format!("{name} names a flag in \"{literal}\""));
        }
    }
    assert!(
        found.is_empty(),
        "the library speaks the command line's language (its types live in src/cli/; library errors name the field or value, and the CLI adds its flag):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_reader_finds_strings_and_flags() {
    let code = "let c = '\"'; fn f<'a>(x: &'a str) { g(\"a \\\" --b\", r#\"raw \"q\" --c\"#, '\\'') }";
    assert_eq!(string_literals(code), vec!["a \\\" --b", "raw \"q\" --c"]);
    assert!(names_a_flag("--resume: no run"));
    assert!(names_a_flag("pass --resume to continue"));
    assert!(!names_a_flag("lifters train --config c.yaml"));
    assert!(!names_a_flag("a -- b, x--y, ---"));
}

/// The items (types, functions, constants, modules) that `code` defines.
fn defined_items(code: &str) -> BTreeSet<&str> {
    let mut out = BTreeSet::new();
    for kw in ["struct ", "enum ", "fn ", "trait ", "type ", "const ", "static ", "mod "] {
        let mut rest = code;
        while let Some(i) = rest.find(kw) {
            let before = rest[..i].chars().next_back();
            rest = &rest[i + kw.len()..];
            if before.is_none_or(|c| !(c.is_alphanumeric() || c == '_')) {
                out.insert(ident_at(rest));
            }
        }
    }
    out
}

#[test]
fn nothing_imports_from_ppo_what_is_not_ppos_own() {
    let mods = modules();
    let ppo: Vec<String> = ["learn", "algo", "ppo"].map(String::from).to_vec();
    let own: BTreeSet<&str> =
        mods.iter().filter(|(m, _)| m.starts_with(&ppo)).flat_map(|(_, code)| defined_items(code)).collect();
    assert!(own.len() > 5, "found only {own:?} in learn::algo::ppo: has PPO moved?");
    for (m, code) in mods.iter().filter(|(m, _)| !m.starts_with(&ppo)) {
        let mut rest = code.as_str();
        while let Some(i) = rest.find("ppo::") {
            rest = &rest[i + "ppo::".len()..];
            let items: Vec<&str> = match rest.strip_prefix('{') {
                Some(inner) => {
                    inner[..inner.find('}').unwrap_or(inner.len())].split(',').map(|s| ident_at(s.trim())).collect()
                }
                None => vec![ident_at(rest)],
            };
            for item in items.into_iter().filter(|s| !s.is_empty() && *s != "self") {
                assert!(
                    own.contains(item),
                    "{} takes `{item}` from ppo, which only passes it on: import it from where it lives",
                    m.join("::")
                );
            }
        }
    }
}
