//! No module circles in the three crates: the modules of `src/**/*.rs` of the bench,
//! `controller/src` and `sim/src`, with an arrow from a module to every module of its
//! own crate it names, form no cycle.
//!
//! The arrows are read from the source text (comments and literals blanked first):
//!
//! * `crate::a::b…` anywhere in code (`use` statements, paths in expressions and
//!   types, grouped `use crate::{a, b::c}`), resolved to the longest prefix that is a
//!   module of the crate;
//! * `super::…` and `self::…` the same way, relative to the module they are written in;
//! * `mod child;` and inline `mod child { … }` declarations: parent → child.
//!
//! A module and its descendants are one room: a child may name its ancestors
//! (`use super::*`, the parent's front types) without that arrow counting, so a child
//! that uses its parent is never a circle by itself. Every other arrow counts, so a
//! child that uses a sibling which uses it back, or a module that uses another module
//! that uses a descendant of the first, is a circle. `src/main.rs` and `src/bin/` are
//! separate crates and are not read. A failing test prints each circle with the file
//! and line of every arrow in it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module path inside its crate (`[]` is the crate root).
type ModPath = Vec<String>;

/// A code token and its line.
type Token = (String, usize);

/// One crate's module graph: every module, and per arrow the place it was first seen.
#[derive(Default)]
struct Graph {
    modules: BTreeSet<ModPath>,
    edges: BTreeMap<(ModPath, ModPath), String>,
}

fn name(m: &[String]) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

/// Replaces comments, string, byte-string, raw-string and char literals with spaces,
/// keeping newlines, so that what is left is code.
fn blank_non_code(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |ch: char| if ch == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < c.len() {
        if c[i] == '/' && c.get(i + 1).copied() == Some('/') {
            while i < c.len() && c[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c[i] == '/' && c.get(i + 1).copied() == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1).copied() == Some('*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1).copied() == Some('/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (c.get(i + 1).copied() == Some('"')
                || (c.get(i + 1).copied() == Some('#') && raw_start(&c[i + 1..])))
            && (i == 0 || !is_ident(c[i - 1]))
        {
            // r"…" or r#"…"#: ends at a quote followed by as many hashes.
            let mut hashes = 0;
            i += 1;
            while c.get(i) == Some(&'#') {
                hashes += 1;
                i += 1;
            }
            i += 1; // the opening quote
            out.push_str(&" ".repeat(hashes + 2));
            while i < c.len() {
                if c[i] == '"' && (0..hashes).all(|k| c.get(i + 1 + k) == Some(&'#')) {
                    out.push_str(&" ".repeat(hashes + 1));
                    i += 1 + hashes;
                    break;
                }
                out.push(blank(c[i]));
                i += 1;
            }
        } else if c[i] == '"' {
            out.push(' ');
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < c.len() {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c[i] == '\''
            && (c.get(i + 2).copied() == Some('\'') || c.get(i + 1).copied() == Some('\\'))
        {
            // A char literal ('x' or an escape), not a lifetime.
            out.push(' ');
            i += 1;
            while i < c.len() && c[i] != '\'' {
                if c[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                out.push(' ');
                i += 1;
            }
            out.push(' ');
            i += 1;
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

fn raw_start(c: &[char]) -> bool {
    let hashes = c.iter().take_while(|&&ch| ch == '#').count();
    c.get(hashes) == Some(&'"')
}

fn is_ident(ch: char) -> bool {
    ch.is_alphanumeric() || ch == '_'
}

/// Code as tokens: identifiers, `::` and single punctuation characters, with lines.
fn tokens(code: &str) -> Vec<(String, usize)> {
    let mut out = Vec::new();
    for (n, line) in code.lines().enumerate() {
        let c: Vec<char> = line.chars().collect();
        let mut i = 0;
        while i < c.len() {
            if is_ident(c[i]) {
                let start = i;
                while i < c.len() && is_ident(c[i]) {
                    i += 1;
                }
                out.push((c[start..i].iter().collect(), n + 1));
            } else if c[i] == ':' && c.get(i + 1) == Some(&':') {
                out.push(("::".into(), n + 1));
                i += 2;
            } else {
                if !c[i].is_whitespace() {
                    out.push((c[i].to_string(), n + 1));
                }
                i += 1;
            }
        }
    }
    out
}

/// The paths a path tree starting at `t[i]` names (`a::b`, `a::{b, c::d}`, `a::*`),
/// each as its segments; `*`, `self` and aliases end a path.
fn path_tree(t: &[(String, usize)], mut i: usize, prefix: &[String], out: &mut Vec<ModPath>) {
    let mut path = prefix.to_vec();
    loop {
        match t.get(i).map(|(s, _)| s.as_str()) {
            Some("{") => {
                // A group: every comma-separated item at this depth is a tree.
                i += 1;
                loop {
                    path_tree(t, i, &path, out);
                    let mut depth = 0;
                    while let Some((s, _)) = t.get(i) {
                        match s.as_str() {
                            "{" => depth += 1,
                            "}" if depth == 0 => break,
                            "}" => depth -= 1,
                            "," if depth == 0 => break,
                            _ => {}
                        }
                        i += 1;
                    }
                    match t.get(i).map(|(s, _)| s.as_str()) {
                        Some(",") => i += 1,
                        _ => return,
                    }
                }
            }
            Some(s) if s.chars().all(is_ident) && s != "self" && s != "as" => {
                path.push(s.to_string());
                if t.get(i + 1).map(|(s, _)| s.as_str()) == Some("::") {
                    i += 2;
                } else {
                    break;
                }
            }
            _ => break,
        }
    }
    out.push(path);
}

/// The module a source file is (`src/a/mod.rs` and `src/a.rs` are `a`).
fn file_module(src: &Path, file: &Path) -> Option<ModPath> {
    let rel = file.strip_prefix(src).ok()?;
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop()?.strip_suffix(".rs")?.to_string();
    if parts.is_empty() && (last == "main" || last == "lib") {
        return (last == "lib").then(Vec::new);
    }
    if parts.first().map(String::as_str) == Some("bin") {
        return None;
    }
    if last != "mod" {
        parts.push(last);
    }
    Some(parts)
}

/// Builds a crate's graph from its files (`(path inside src, text)`).
fn graph(files: &[(PathBuf, String)]) -> Graph {
    let mut g = Graph::default();
    let parsed: Vec<(ModPath, String, Vec<Token>)> = files
        .iter()
        .filter_map(|(path, text)| {
            let module = file_module(Path::new(""), path)?;
            Some((
                module,
                path.display().to_string(),
                tokens(&blank_non_code(text)),
            ))
        })
        .collect();
    // Pass 1: every module (files, and inline modules inside them).
    for (module, _, t) in &parsed {
        g.modules.insert(module.clone());
        walk(module, t, |current, _, _| {
            g.modules.insert(current.to_vec());
        });
    }
    // Pass 2: the arrows.
    for (module, file, t) in &parsed {
        let mut found: Vec<(ModPath, ModPath, usize)> = Vec::new();
        walk(module, t, |current, i, line| {
            let mut targets = Vec::new();
            match t[i].0.as_str() {
                "mod" => {
                    if let Some((child, _)) = t.get(i + 1) {
                        let mut c = current.to_vec();
                        c.push(child.clone());
                        targets.push(c);
                    }
                }
                "crate" | "super" | "self"
                    if t.get(i + 1).map(|(s, _)| s.as_str()) == Some("::")
                        && (i == 0 || t[i - 1].0 != "::") =>
                {
                    let mut base = match t[i].0.as_str() {
                        "crate" => Vec::new(),
                        _ => current.to_vec(),
                    };
                    let mut j = i;
                    while t.get(j).map(|(s, _)| s.as_str()) == Some("super")
                        && t.get(j + 1).map(|(s, _)| s.as_str()) == Some("::")
                    {
                        base.pop();
                        j += 2;
                    }
                    if t[i].0 != "super" {
                        j = i + 2;
                    }
                    let mut paths = Vec::new();
                    path_tree(t, j, &base, &mut paths);
                    targets.extend(paths);
                }
                _ => {}
            }
            for path in targets {
                found.push((current.to_vec(), path, line));
            }
        });
        for (from, path, line) in found {
            let Some(to) = (0..=path.len())
                .rev()
                .map(|k| path[..k].to_vec())
                .find(|p| g.modules.contains(p))
            else {
                continue;
            };
            // A module naming itself or one of its ancestors is inside one room.
            if to == from || from.starts_with(&to) {
                continue;
            }
            g.edges
                .entry((from, to))
                .or_insert_with(|| format!("{file}:{line}"));
        }
    }
    g
}

/// Calls `f(current module, token index, line)` at every token, tracking inline
/// `mod name { … }` blocks (the module they open is `current` inside them; the
/// `mod` token itself belongs to the enclosing module).
fn walk(file_module: &[String], t: &[(String, usize)], mut f: impl FnMut(&[String], usize, usize)) {
    let mut current: ModPath = file_module.to_vec();
    let mut depth = 0usize;
    let mut open: Vec<usize> = Vec::new(); // brace depth at which each inline module opened
    for i in 0..t.len() {
        f(&current, i, t[i].1);
        match t[i].0.as_str() {
            "{" => {
                let is_mod = i >= 2 && t[i - 2].0 == "mod" && t[i - 1].0.chars().all(is_ident);
                if is_mod {
                    current.push(t[i - 1].0.clone());
                    open.push(depth);
                }
                depth += 1;
            }
            "}" => {
                depth = depth.saturating_sub(1);
                if open.last() == Some(&depth) {
                    open.pop();
                    current.pop();
                }
            }
            _ => {}
        }
    }
}

/// Every circle (strongly connected set of more than one module), each as one cycle
/// through it with the place of every arrow.
fn circles(g: &Graph) -> Vec<String> {
    let mut next: BTreeMap<&ModPath, Vec<&ModPath>> = BTreeMap::new();
    for (from, to) in g.edges.keys() {
        next.entry(from).or_default().push(to);
    }
    let reach = |from: &ModPath| -> BTreeMap<ModPath, ModPath> {
        // Breadth first: every reachable module with the module it was reached from.
        let mut parent = BTreeMap::new();
        let mut queue = std::collections::VecDeque::from([from.clone()]);
        while let Some(m) = queue.pop_front() {
            for &n in next.get(&m).into_iter().flatten() {
                if !parent.contains_key(n) {
                    parent.insert(n.clone(), m.clone());
                    queue.push_back(n.clone());
                }
            }
        }
        parent
    };
    let mut seen: BTreeSet<ModPath> = BTreeSet::new();
    let mut out = Vec::new();
    for m in &g.modules {
        if seen.contains(m) {
            continue;
        }
        let parent = reach(m);
        if !parent.contains_key(m) {
            continue;
        }
        // Walk back from m to m: the shortest cycle through m.
        let mut cycle = vec![m.clone()];
        let mut at = parent[m].clone();
        while &at != m {
            cycle.push(at.clone());
            at = parent[&at].clone();
        }
        cycle.push(m.clone());
        cycle.reverse();
        let mut text = name(m);
        for pair in cycle.windows(2) {
            let place = &g.edges[&(pair[0].clone(), pair[1].clone())];
            text += &format!(" -> {} ({place})", name(&pair[1]));
        }
        // Every module on a path back to m is in its circle: report the circle once,
        // with all its modules.
        let members: Vec<&ModPath> = parent.keys().filter(|n| reach(n).contains_key(m)).collect();
        text += &format!(
            "\n    (the circle holds: {})",
            members
                .iter()
                .map(|n| name(n))
                .collect::<Vec<_>>()
                .join(", ")
        );
        seen.extend(members.into_iter().cloned());
        out.push(text);
    }
    out
}

/// `(path inside src, text)` of every `.rs` file under `src`, sorted.
fn read_sources(src: &Path) -> Vec<(PathBuf, String)> {
    fn visit(dir: &Path, src: &Path, out: &mut Vec<(PathBuf, String)>) {
        let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        for entry in entries {
            let path = entry.expect("a directory entry").path();
            if path.is_dir() {
                visit(&path, src, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let text = std::fs::read_to_string(&path)
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                let rel = path.strip_prefix(src).expect("under src").to_path_buf();
                out.push((rel, text));
            }
        }
    }
    let mut out = Vec::new();
    visit(src, src, &mut out);
    out.sort();
    out
}

fn crate_src(dir: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(dir).join("src")
}

fn assert_no_circle(dir: &str) {
    let g = graph(&read_sources(&crate_src(dir)));
    assert!(
        g.modules.len() > 3,
        "{dir}: only {} modules read",
        g.modules.len()
    );
    let found = circles(&g);
    assert!(
        found.is_empty(),
        "module circles in {dir}/src:\n  {}",
        found.join("\n  ")
    );
}

#[test]
fn the_bench_has_no_module_circle() {
    assert_no_circle(".");
}

#[test]
fn the_controller_has_no_module_circle() {
    assert_no_circle("controller");
}

#[test]
fn the_plant_has_no_module_circle() {
    assert_no_circle("sim");
}

/// The checker itself: arrows read from every form, the parent/child rule, and a
/// circle found and printed.
fn files(list: &[(&str, &str)]) -> Vec<(PathBuf, String)> {
    list.iter()
        .map(|(p, t)| (PathBuf::from(p), t.to_string()))
        .collect()
}

#[test]
fn arrows_are_read_from_every_path_form() {
    let g = graph(&files(&[
        ("lib.rs", "mod a; mod b; pub mod c; mod d;"),
        (
            "a.rs",
            "use crate::{b::X, c::{self, y::Z}};\n// use crate::d;\nconst S: &str = \"crate::d::Q\";",
        ),
        ("b.rs", "fn f() { let _ = super::d::g(); }"),
        ("c/mod.rs", "pub mod y; mod inner { use super::super::a; }"),
        ("c/y.rs", "use super::*; use self::deeper as _;"),
        ("d.rs", "fn g() {} #[cfg(test)] mod tests { use super::*; use crate::c::y; }"),
    ]));
    let arrows: BTreeSet<(String, String)> =
        g.edges.keys().map(|(f, t)| (name(f), name(t))).collect();
    let want = [
        ("crate", "a"),
        ("crate", "b"),
        ("crate", "c"),
        ("crate", "d"),
        ("a", "b"),
        ("a", "c"),
        ("a", "c::y"),
        ("b", "d"),
        ("c", "c::y"),
        ("c", "c::inner"),
        ("c::inner", "a"),
        ("d", "d::tests"),
        ("d::tests", "c::y"),
    ];
    let want: BTreeSet<(String, String)> = want
        .iter()
        .map(|(f, t)| (f.to_string(), t.to_string()))
        .collect();
    assert_eq!(
        arrows, want,
        "comments and strings name nothing; children may use parents"
    );
    // a -> c -> c::inner -> a
    let found = circles(&g);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(
        found[0].starts_with("a -> c (a.rs:1) -> c::inner (c/mod.rs:1) -> a (c/mod.rs:1)"),
        "{}",
        found[0]
    );
}

#[test]
fn a_back_import_into_the_bench_is_a_circle() {
    // The judge reads tick records; if it named the closed loop (which builds a run
    // from a scenario, whose `[judge]` table is the judge's), the floors would tangle.
    let mut sources = read_sources(&crate_src("."));
    let judge = sources
        .iter_mut()
        .find(|(p, _)| p == Path::new("judge.rs"))
        .expect("src/judge.rs");
    judge.1 += "\n#[allow(unused)]\nuse crate::closed_loop::ClosedLoop;\n";
    let found = circles(&graph(&sources));
    assert!(
        found
            .iter()
            .any(|c| c.contains("judge") && c.contains("closed_loop")),
        "no circle found: {found:?}"
    );
}
