//! Layers that point one way: reads `src/`, finds every module-to-module import (`use crate::…`,
//! `use super::…`, and paths such as `crate::io::cloud::f(…)` in code) and fails on an import
//! cycle between the children of any module (the top-level modules included), and on `io`
//! importing a module above it.
//!
//! Run `cargo test --test layers -- --nocapture` to print the edges of every cycle found. The
//! scanner is a text scan, not a parser: it blanks comments, strings and char literals, follows
//! inline `mod name { … }` blocks (so `use super::*` in `mod tests` points at its own file) and
//! expands use trees (`{a, b::{c, self}}`). A path is charged to the longest module it names.
//! Test modules (`mod tests`, `tests.rs`) are left out: a test may use its siblings.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Imports on branches still being redesigned elsewhere (issue 25): each is `(from, to)`,
/// module prefixes. Remove an entry when its cycle is gone, so it can't come back.
const KNOWN: &[(&str, &str, &str)] = &[];

/// Top-level modules `io` may import: the model it reads and writes and plain helpers.
const IO_MAY_IMPORT: &[&str] = &["io", "scene", "labels", "progress", "text"];

type Module = Vec<String>;

/// Every `.rs` file of the library under `src/` (not `main.rs` and the binary's `cli`) with the
/// module it holds.
fn library_files(src: &Path) -> Vec<(PathBuf, Module)> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .expect("read src/")
            .map(|e| e.expect("dir entry").path())
            .collect();
        entries.sort();
        for path in entries {
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    let mut files = Vec::new();
    walk(src, &mut files);
    files
        .into_iter()
        .filter_map(|path| {
            let rel = path.strip_prefix(src).expect("under src/");
            let mut parts: Vec<String> = rel
                .iter()
                .map(|p| p.to_string_lossy().into_owned())
                .collect();
            let last = parts.pop().expect("a file name");
            let stem = last.trim_end_matches(".rs").to_string();
            if parts.is_empty() && (stem == "lib" || stem == "main") {
                return None;
            }
            if parts.first().is_some_and(|p| p == "cli") || (parts.is_empty() && stem == "cli") {
                return None;
            }
            if stem != "mod" {
                parts.push(stem);
            }
            Some((path, parts))
        })
        .collect()
}

/// The source with comments, strings and char literals blanked to spaces (newlines kept).
fn blank(src: &str) -> String {
    let b: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    let blank_to = |out: &mut String, from: &[char]| {
        for c in from {
            out.push(if *c == '\n' { '\n' } else { ' ' });
        }
    };
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            let end = (i..b.len()).find(|&j| b[j] == '\n').unwrap_or(b.len());
            blank_to(&mut out, &b[i..end]);
            i = end;
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            let mut j = i;
            while j < b.len() {
                if b[j] == '/' && b.get(j + 1) == Some(&'*') {
                    depth += 1;
                    j += 2;
                } else if b[j] == '*' && b.get(j + 1) == Some(&'/') {
                    depth -= 1;
                    j += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    j += 1;
                }
            }
            let end = j.min(b.len());
            blank_to(&mut out, &b[i..end]);
            i = end;
        } else if c == 'r'
            && (next == Some('"') || next == Some('#'))
            && !b
                .get(i.wrapping_sub(1))
                .is_some_and(|p| p.is_alphanumeric() || *p == '_')
        {
            // raw string r"…" or r#"…"#
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= b.len() {
                    break;
                }
                if b[j] == '"' && (0..hashes).all(|h| b.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            blank_to(&mut out, &b[i..j.min(b.len())]);
            i = j;
        } else if c == '"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != '"' {
                if b[j] == '\\' {
                    j += 1;
                }
                j += 1;
            }
            let end = (j + 1).min(b.len());
            blank_to(&mut out, &b[i..end]);
            i = end;
        } else if c == '\'' {
            // a char literal ('x', '\n', '\u{..}') or a lifetime ('a)
            let close = if next == Some('\\') {
                (i + 2..b.len().min(i + 12)).find(|&j| b[j] == '\'')
            } else if b.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match close {
                Some(j) => {
                    blank_to(&mut out, &b[i..=j]);
                    i = j + 1;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Sep,
    Open,
    Close,
    Comma,
    Semi,
    Star,
    Other(char),
}

fn tokens(code: &str) -> Vec<Tok> {
    let b: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < b.len() && (b[i].is_alphanumeric() || b[i] == '_') {
                i += 1;
            }
            out.push(Tok::Ident(b[start..i].iter().collect()));
            continue;
        }
        if c.is_ascii_digit() {
            while i < b.len() && (b[i].is_alphanumeric() || b[i] == '_' || b[i] == '.') {
                i += 1;
            }
            continue;
        }
        if c == ':' && b.get(i + 1) == Some(&':') {
            out.push(Tok::Sep);
            i += 2;
            continue;
        }
        match c {
            '{' => out.push(Tok::Open),
            '}' => out.push(Tok::Close),
            ',' => out.push(Tok::Comma),
            ';' => out.push(Tok::Semi),
            '*' => out.push(Tok::Star),
            c if c.is_whitespace() => {}
            c => out.push(Tok::Other(c)),
        }
        i += 1;
    }
    out
}

/// Expand the use tree starting at `toks[*i]` under `prefix`, pushing full paths.
fn use_tree(toks: &[Tok], i: &mut usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    let mut path = prefix;
    loop {
        match toks.get(*i) {
            Some(Tok::Ident(s)) if s == "self" && !path.is_empty() => {
                *i += 1;
            }
            Some(Tok::Ident(s)) => {
                path.push(s.clone());
                *i += 1;
            }
            Some(Tok::Star) => {
                *i += 1;
            }
            Some(Tok::Open) => {
                *i += 1;
                loop {
                    match toks.get(*i) {
                        Some(Tok::Close) => {
                            *i += 1;
                            break;
                        }
                        Some(Tok::Comma) => *i += 1,
                        None => return,
                        _ => use_tree(toks, i, path.clone(), out),
                    }
                }
                return;
            }
            _ => break,
        }
        match toks.get(*i) {
            Some(Tok::Sep) => *i += 1,
            Some(Tok::Ident(s)) if s == "as" => {
                *i += 2;
                break;
            }
            _ => break,
        }
    }
    out.push(path);
}

/// Module-qualified paths a file uses, each with the module it is written in.
fn paths_in(code: &str, file_module: &Module) -> Vec<(Module, Vec<String>)> {
    let toks = tokens(code);
    let mut out = Vec::new();
    // inline modules: (brace depth at which it closes, name)
    let mut inline: Vec<(usize, String)> = Vec::new();
    let mut depth = 0usize;
    let mut i = 0;
    let here = |inline: &[(usize, String)]| {
        let mut m = file_module.clone();
        m.extend(inline.iter().map(|(_, n)| n.clone()));
        m
    };
    while i < toks.len() {
        match &toks[i] {
            Tok::Open => {
                depth += 1;
                i += 1;
            }
            Tok::Close => {
                if inline.last().is_some_and(|(d, _)| *d == depth) {
                    inline.pop();
                }
                depth = depth.saturating_sub(1);
                i += 1;
            }
            Tok::Ident(kw) if kw == "mod" => {
                if let (Some(Tok::Ident(name)), Some(Tok::Open)) =
                    (toks.get(i + 1), toks.get(i + 2))
                {
                    inline.push((depth + 1, name.clone()));
                    depth += 1;
                    i += 3;
                } else {
                    i += 1;
                }
            }
            Tok::Ident(kw) if kw == "use" => {
                i += 1;
                let mut trees = Vec::new();
                use_tree(&toks, &mut i, Vec::new(), &mut trees);
                let m = here(&inline);
                out.extend(trees.into_iter().map(|p| (m.clone(), p)));
            }
            Tok::Ident(start)
                if (start == "crate" || start == "super" || start == "self")
                    && toks.get(i + 1) == Some(&Tok::Sep)
                    && !matches!(i.checked_sub(1).and_then(|j| toks.get(j)), Some(Tok::Sep)) =>
            {
                let mut path = vec![start.clone()];
                let mut j = i + 1;
                while toks.get(j) == Some(&Tok::Sep) {
                    match toks.get(j + 1) {
                        Some(Tok::Ident(s)) => {
                            path.push(s.clone());
                            j += 2;
                        }
                        _ => break,
                    }
                }
                out.push((here(&inline), path));
                i = j;
            }
            _ => i += 1,
        }
    }
    out
}

/// The module a path names (its longest prefix that is a module), or `None` for outside crates.
fn resolve(from: &Module, path: &[String], modules: &BTreeSet<Module>) -> Option<Module> {
    let mut full: Vec<String> = Vec::new();
    let mut rest = path;
    match path.first().map(String::as_str) {
        Some("crate") => rest = &path[1..],
        Some("self") => {
            full = from.clone();
            rest = &path[1..];
        }
        Some("super") => {
            full = from.clone();
            while rest.first().is_some_and(|s| s == "super") {
                full.pop();
                rest = &rest[1..];
            }
        }
        _ => return None,
    }
    full.extend(rest.iter().cloned());
    (0..=full.len())
        .rev()
        .map(|n| full[..n].to_vec())
        .find(|m| modules.contains(m))
}

struct Graph {
    /// parent module -> child -> children it imports, with one example `from -> to` each
    edges: BTreeMap<Module, BTreeMap<String, BTreeMap<String, String>>>,
    /// top-level module -> top-level modules it imports, with an example
    top: BTreeMap<String, BTreeMap<String, String>>,
}

fn graph() -> Graph {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let files = library_files(&src);
    let mut texts = Vec::new();
    let mut modules: BTreeSet<Module> = BTreeSet::new();
    modules.insert(Vec::new());
    for (path, module) in &files {
        let code = blank(&std::fs::read_to_string(path).expect("read a source file"));
        for (m, _) in paths_in(&code, module) {
            modules.insert(m);
        }
        modules.insert(module.clone());
        texts.push((module.clone(), code));
    }
    let mut g = Graph {
        edges: BTreeMap::new(),
        top: BTreeMap::new(),
    };
    for (module, code) in &texts {
        for (from, path) in paths_in(code, module) {
            if from.iter().any(|s| s == "tests") {
                continue; // test code may use its siblings (a dev-dependency, not a layer)
            }
            let Some(to) = resolve(&from, &path, &modules) else {
                continue;
            };
            let (f, t) = (from.join("::"), to.join("::"));
            if KNOWN.iter().any(|(a, b, _)| under(&f, a) && under(&t, b)) {
                continue;
            }
            // the children of their deepest common ancestor
            let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
            if common == from.len() || common == to.len() {
                continue; // a module and its own ancestor or descendant
            }
            let parent = from[..common].to_vec();
            let example = format!("{f} -> {}", path.join("::"));
            if common == 0 {
                g.top
                    .entry(from[0].clone())
                    .or_default()
                    .entry(to[0].clone())
                    .or_insert_with(|| example.clone());
            }
            g.edges
                .entry(parent)
                .or_default()
                .entry(from[common].clone())
                .or_default()
                .entry(to[common].clone())
                .or_insert(example);
        }
    }
    g
}

fn under(module: &str, prefix: &str) -> bool {
    module == prefix || module.starts_with(&format!("{prefix}::"))
}

/// The strongly connected components of more than one node (Tarjan).
fn cycles(edges: &BTreeMap<String, BTreeMap<String, String>>) -> Vec<Vec<String>> {
    struct State<'a> {
        edges: &'a BTreeMap<String, BTreeMap<String, String>>,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on_stack: BTreeSet<&'a str>,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a str) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on_stack.insert(v);
        if let Some(next) = s.edges.get(v) {
            for w in next.keys() {
                let w = w.as_str();
                if !s.index.contains_key(w) {
                    visit(s, w);
                    let lw = s.low[w];
                    let lv = s.low.get_mut(v).expect("visited");
                    *lv = (*lv).min(lw);
                } else if s.on_stack.contains(w) {
                    let iw = s.index[w];
                    let lv = s.low.get_mut(v).expect("visited");
                    *lv = (*lv).min(iw);
                }
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on_stack.remove(w);
                comp.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.out.push(comp);
            }
        }
    }
    let mut s = State {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !s.index.contains_key(v.as_str()) {
            visit(&mut s, v);
        }
    }
    s.out
}

#[test]
fn no_import_cycles() {
    let g = graph();
    let mut found = Vec::new();
    for (parent, edges) in &g.edges {
        for comp in cycles(edges) {
            let name = if parent.is_empty() {
                "crate".to_string()
            } else {
                parent.join("::")
            };
            let mut lines = Vec::new();
            for a in &comp {
                for b in &comp {
                    if let Some(ex) = edges.get(a).and_then(|e| e.get(b)) {
                        lines.push(format!("    {a} -> {b}   ({ex})"));
                    }
                }
            }
            found.push(format!(
                "in {name}: {{{}}}\n{}",
                comp.join(", "),
                lines.join("\n")
            ));
        }
    }
    for f in &found {
        println!("{f}");
    }
    assert!(found.is_empty(), "import cycles:\n{}", found.join("\n"));
}

#[test]
fn io_imports_nothing_above_it() {
    let g = graph();
    let bad: Vec<String> = g
        .top
        .get("io")
        .into_iter()
        .flatten()
        .filter(|(to, _)| !IO_MAY_IMPORT.contains(&to.as_str()))
        .map(|(to, ex)| format!("io -> {to} ({ex})"))
        .collect();
    assert!(bad.is_empty(), "io imports above it:\n{}", bad.join("\n"));
}

#[test]
fn the_scanner_sees_the_known_shapes() {
    let code = blank(
        "use super::{a::B, c::{self, d}};\nuse crate::x::y as z;\n// use crate::q;\n\
         fn f() { let s = \"crate::w::v\"; crate::p::q::r(); }\nmod tests { use super::*; }",
    );
    let m: Module = vec!["top".into(), "here".into()];
    let paths: Vec<String> = paths_in(&code, &m)
        .into_iter()
        .map(|(from, p)| format!("{}:{}", from.join("::"), p.join("::")))
        .collect();
    assert_eq!(
        paths,
        [
            "top::here:super::a::B",
            "top::here:super::c",
            "top::here:super::c::d",
            "top::here:crate::x::y",
            "top::here:crate::p::q::r",
            "top::here::tests:super",
        ]
    );
}
