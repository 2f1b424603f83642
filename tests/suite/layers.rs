//! The layers of `src/` import in one direction, and no file imports from a
//! file that imports it back (docs/architecture.md, "Layers").
//!
//! Every `crate::…` and `super::…` path outside comments and outside
//! `#[cfg(test)]` modules counts as an import of the module it names (the
//! longest prefix that is a file of `src/`). A file may import its own
//! top-level module's files, and the modules of lower layers; never a module
//! of its own layer or one above. Within a module, the files' imports must
//! not form a cycle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layers, lowest first: a module may import only from rows above its own.
const LAYERS: &[&[&str]] = &[
    &["output", "testing", "interrupt"],
    &["error"],
    &["grid"],
    &["fluid", "ib", "rod", "stokes"],
    &["diagnostics"],
    &["model"],
    &["time_step", "settle"],
    &["record", "checkpoint"],
    &["simulation", "render"],
    &["scene"],
    &["start"],
    &["run", "playback"],
    &["study"],
];

fn layer_of(top: &str) -> Option<usize> {
    LAYERS.iter().position(|row| row.contains(&top))
}

/// The module path of a source file: `src/record/sink.rs` → `record::sink`,
/// `src/record/mod.rs` → `record`, `src/lib.rs` → ``.
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).expect("under src");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap_or_default();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts.join("::")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read src") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without comments, string literals and `#[cfg(test)]`
/// modules (a test may build its fixtures from any layer).
fn code_of(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        let t = line.trim_start();
        if t.starts_with("#[cfg(test)]") {
            // Skip the item that follows: to its closing brace at the same indent.
            let indent = line.len() - t.len();
            for l in lines.by_ref() {
                let lt = l.trim_start();
                if l.len() - lt.len() == indent && lt.starts_with('}') {
                    break;
                }
                if l.len() - lt.len() == indent && lt.ends_with(';') && !lt.contains('{') {
                    break;
                }
            }
            continue;
        }
        let mut code = String::new();
        let mut chars = line.chars().peekable();
        let mut in_str = false;
        while let Some(c) = chars.next() {
            if in_str {
                if c == '\\' {
                    chars.next();
                } else if c == '"' {
                    in_str = false;
                }
                continue;
            }
            if c == '"' {
                in_str = true;
                continue;
            }
            if c == '/' && chars.peek() == Some(&'/') {
                break;
            }
            code.push(c);
        }
        out.push_str(&code);
        out.push('\n');
    }
    out
}

/// Every module path a file's code names with `crate::` or `super::`,
/// with grouped imports `crate::a::{b, c::d}` expanded.
fn references(module: &str, is_mod_file: bool, code: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    // The module `super` names from this file.
    let mut parent: Vec<&str> = module.split("::").filter(|s| !s.is_empty()).collect();
    // `super` of a::b is a, whether b is a/b.rs or a/b/mod.rs.
    let _ = is_mod_file;
    parent.pop();
    let super_prefix = parent.join("::");
    let bytes: Vec<char> = code.chars().collect();
    let text: String = bytes.iter().collect();
    for (start, base) in [("crate::", String::new()), ("super::", super_prefix)] {
        let mut from = 0;
        while let Some(i) = text[from..].find(start) {
            let at = from + i;
            from = at + start.len();
            // Not part of a longer identifier (e.g. `ibrod_crate::`).
            if at > 0 {
                let prev = text[..at].chars().last().unwrap_or(' ');
                if prev.is_alphanumeric() || prev == '_' {
                    continue;
                }
            }
            for path in expand(&text[from..]) {
                let full = if base.is_empty() {
                    path
                } else if path.is_empty() {
                    base.clone()
                } else {
                    format!("{base}::{path}")
                };
                found.insert(full);
            }
            if start == "super::" && text[from..].starts_with('*') {
                found.insert(parent.join("::"));
            }
        }
    }
    found
}

/// The paths of `a::b::{c, d::e}` (text after `crate::`): `a::b::c`, `a::b::d::e`.
fn expand(rest: &str) -> Vec<String> {
    let mut head = String::new();
    let mut chars = rest.chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_alphanumeric() || c == '_' || c == ':' {
            head.push(c);
            chars.next();
        } else {
            break;
        }
    }
    let head = head.trim_end_matches(':').to_string();
    if chars.peek() == Some(&'{') && rest[head.len()..].trim_start_matches(':').starts_with('{') {
        // Grouped: take the brace group.
        let group_start = rest.find('{').unwrap_or(0) + 1;
        let mut depth = 1;
        let mut end = group_start;
        for (i, c) in rest[group_start..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = group_start + i;
                        break;
                    }
                }
                _ => {}
            }
        }
        let inner = &rest[group_start..end];
        let mut parts = Vec::new();
        let mut depth = 0;
        let mut cur = String::new();
        for c in inner.chars() {
            match c {
                '{' => {
                    depth += 1;
                    cur.push(c)
                }
                '}' => {
                    depth -= 1;
                    cur.push(c)
                }
                ',' if depth == 0 => {
                    parts.push(std::mem::take(&mut cur));
                }
                _ => cur.push(c),
            }
        }
        parts.push(cur);
        let mut out = Vec::new();
        for p in parts {
            let p = p.trim();
            if p.is_empty() || p == "self" {
                out.push(head.clone());
                continue;
            }
            for sub in expand(p) {
                out.push(if head.is_empty() {
                    sub
                } else {
                    format!("{head}::{sub}")
                });
            }
        }
        out
    } else {
        vec![head]
    }
}

/// The longest prefix of `path` that is a module of `modules`.
fn target<'a>(path: &str, modules: &'a BTreeSet<String>) -> Option<&'a String> {
    let parts: Vec<&str> = path.split("::").collect();
    (1..=parts.len())
        .rev()
        .map(|n| parts[..n].join("::"))
        .find_map(|p| modules.get(&p))
}

struct Graph {
    /// module → the modules its code names.
    edges: BTreeMap<String, BTreeSet<String>>,
}

fn graph() -> Graph {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut modules = BTreeSet::new();
    let mut code = BTreeMap::new();
    for f in &files {
        let rel = f.strip_prefix(&src).expect("under src");
        // The binary's command line is a front end of its own crate.
        if rel.starts_with("cli") || rel == Path::new("main.rs") {
            continue;
        }
        let m = module_of(&src, f);
        let is_mod = f
            .file_name()
            .is_some_and(|n| n == "mod.rs" || n == "lib.rs");
        let text = std::fs::read_to_string(f).expect("read");
        code.insert(m.clone(), (is_mod, code_of(&text)));
        modules.insert(m);
    }
    let mut edges = BTreeMap::new();
    for (m, (is_mod, text)) in &code {
        let refs = references(m, *is_mod, text);
        let targets: BTreeSet<String> = refs
            .iter()
            .filter_map(|r| target(r, &modules))
            .filter(|t| *t != m)
            .cloned()
            .collect();
        edges.insert(m.clone(), targets);
    }
    Graph { edges }
}

fn top(module: &str) -> &str {
    module.split("::").next().unwrap_or("")
}

/// Upward or sideways imports between top-level modules: `(from, to)`.
fn layer_violations(g: &Graph) -> Vec<String> {
    let mut bad = Vec::new();
    for (from, tos) in &g.edges {
        let ft = top(from);
        if ft.is_empty() {
            continue;
        }
        let Some(fl) = layer_of(ft) else {
            bad.push(format!("{from}: module `{ft}` has no layer in LAYERS"));
            continue;
        };
        for to in tos {
            let tt = top(to);
            if tt == ft || tt.is_empty() {
                continue;
            }
            match layer_of(tt) {
                Some(tl) if tl < fl => {}
                Some(tl) => bad.push(format!(
                    "{from} (layer {fl}) imports {to} (layer {tl}): a module may import only from lower layers"
                )),
                None => bad.push(format!("{to}: module `{tt}` has no layer in LAYERS")),
            }
        }
    }
    bad
}

/// A cycle among the files' imports, if any, as `a -> b -> … -> a`.
fn find_cycle(g: &Graph) -> Option<String> {
    fn visit(
        n: &str,
        g: &Graph,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<String> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for t in g.edges.get(n).into_iter().flatten() {
            match state.get(t.as_str()).copied().unwrap_or(0) {
                0 => {
                    if let Some(c) = visit(t, g, state, stack) {
                        return Some(c);
                    }
                }
                1 => {
                    let i = stack.iter().position(|s| s == t).unwrap_or(0);
                    let mut cycle = stack[i..].to_vec();
                    cycle.push(t.clone());
                    return Some(cycle.join(" -> "));
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in g.edges.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(n, g, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn no_module_imports_from_its_own_layer_or_above() {
    let g = graph();
    assert!(g.edges.len() > 40, "read {} modules", g.edges.len());
    let bad = layer_violations(&g);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn no_file_imports_a_file_that_imports_it_back() {
    let g = graph();
    if let Some(c) = find_cycle(&g) {
        panic!("import cycle: {c}");
    }
}

#[test]
fn the_checker_sees_grouped_super_and_upward_imports() {
    let modules: BTreeSet<String> = ["record", "record::sink", "model", "study", "study::bench"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let code = code_of(
        "use super::sink::{Frame, Recorder};\nuse crate::{model::Model, study::bench};\n// crate::study::x in a comment\n#[cfg(test)]\nmod tests {\n    use crate::study::bench;\n}\n",
    );
    let refs: BTreeSet<String> = references("record::mcap_log", false, &code)
        .iter()
        .filter_map(|r| target(r, &modules).cloned())
        .collect();
    let want: BTreeSet<String> = ["record::sink", "model", "study::bench"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(refs, want);
    // An upward import is reported, and a cycle is found.
    let mut g = Graph {
        edges: BTreeMap::new(),
    };
    g.edges
        .insert("model".into(), ["study::bench".to_string()].into());
    g.edges
        .insert("study::bench".into(), ["model".to_string()].into());
    assert_eq!(layer_violations(&g).len(), 1);
    assert!(find_cycle(&g).is_some());
}
