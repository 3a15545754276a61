//! The import structure of src/: no file imports from a layer above its own (the order of
//! src/lib.rs's crate docs, [`LAYERS`]) and there is no import circle, neither among files nor
//! among top-level modules.
//!
//! What counts as an import of file B by file A:
//! - Paths are read from `use` declarations and from every `crate::`, `super::`, `self::` and
//!   `$crate::` path in A's code, and from paths that start with the name of a child module.
//!   Comments, string literals and `#[cfg(test)]` items are left out (unit tests may reach any
//!   layer), and so are src/main.rs (the program, a client of the library), src/lib.rs (the table
//!   of modules) and test-only modules.
//! - A path names the file of the deepest module in it. When that file imports or re-exports the
//!   item the path goes on to name (`use`, `pub use`), the path names the file the item comes
//!   from, followed to the file that defines it: `use super::Measurements` in a child of
//!   fitting/, where fitting/mod.rs re-exports `data::Measurements`, imports fitting/data.rs; an
//!   item defined in mod.rs itself (`use super::FitResult`) imports mod.rs.
//! - A mod.rs does not import its children by declaring or re-exporting them (`pub mod x;`,
//!   `pub use x::Item;` are the module's table of contents), but code in a mod.rs that uses a
//!   child's item, under any name, imports that child; so does a mod.rs's private `use`.
//! - A file's layer is that of its top-level module (its first folder or file under src/).
//!   Files of one module may import each other in one direction; modules of one layer too.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The layers, lowest first: the order of src/lib.rs's crate docs. A module may import from its
/// own layer and those before it.
const LAYERS: &[&[&str]] = &[
    &["os"],
    &["linalg"],
    &["physics"],
    &["discretisation"],
    &["observables"],
    &["ffi"],
    &["kernels"],
    &["sundials"],
    &["integrators"],
    &["sensitivity"],
    &["simulation"],
    &["io"],
    &["checkpoint"],
    &["folder"],
    &["convergence"],
    &["reference"],
    &["validation", "sweep", "figures", "reproduction", "fitting"],
    &["comparison"],
    &["cli"],
];

/// Imports from a higher layer that src/ still has, as (importer, imported) under src/: the
/// check skips them, and fails once one is gone, so that the list only shrinks.
const KNOWN_UPWARD: &[(&str, &str)] = &[];

/// Circles among files that src/ still has, each as the files it may involve: a circle within
/// one of these sets passes, one that reaches a file outside it fails, and so does a set none
/// of whose circles is left.
const KNOWN_CIRCLES: &[&[&str]] = &[];

/// Modules compiled for unit tests only (`#[cfg(test)] mod ...;` in src/lib.rs).
const TEST_ONLY: &[&str] = &["test_util"];

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    PathSep,
    Punct(char),
}

#[derive(Clone, Debug)]
struct Token {
    tok: Tok,
    line: usize,
}

impl Token {
    fn is_ident(&self, s: &str) -> bool {
        matches!(&self.tok, Tok::Ident(x) if x == s)
    }
    fn is_punct(&self, c: char) -> bool {
        self.tok == Tok::Punct(c)
    }
}

/// Rust source as identifiers, `::` and punctuation, without comments, literals and lifetimes.
fn lex(src: &str) -> Vec<Token> {
    let c: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut line = 1;
    let mut i = 0;
    let ident_start = |ch: char| ch.is_alphabetic() || ch == '_';
    let ident_char = |ch: char| ch.is_alphanumeric() || ch == '_';
    // Skips a string literal whose opening quote is at `j` (`hashes` for a raw string).
    let skip_string = |mut j: usize, raw: bool, hashes: usize, line: &mut usize| -> usize {
        j += 1;
        while j < c.len() {
            match c[j] {
                '\n' => *line += 1,
                '\\' if !raw => {
                    if c.get(j + 1) == Some(&'\n') {
                        *line += 1;
                    }
                    j += 1;
                }
                '"' if (0..hashes).all(|k| c.get(j + 1 + k) == Some(&'#')) => {
                    return j + 1 + hashes;
                }
                _ => {}
            }
            j += 1;
        }
        j
    };
    while i < c.len() {
        let ch = c[i];
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch == '/' && c.get(i + 1) == Some(&'/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && c.get(i + 1) == Some(&'*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if c[i] == '\n' {
                        line += 1;
                    }
                    i += 1;
                }
            }
        } else if ch == '"' {
            i = skip_string(i, false, 0, &mut line);
        } else if (ch == 'r' || ch == 'b') && {
            // r"..", r#".."#, b"..", br"..", br#".."#
            let mut j = i + 1;
            if ch == 'b' && c.get(j) == Some(&'r') {
                j += 1;
            }
            let raw = ch == 'r' || j > i + 1;
            while raw && c.get(j) == Some(&'#') {
                j += 1;
            }
            c.get(j) == Some(&'"') && (raw || ch == 'b')
        } {
            let mut j = i + 1;
            if ch == 'b' && c.get(j) == Some(&'r') {
                j += 1;
            }
            let raw = ch == 'r' || j > i + 1;
            let start = j;
            while c.get(j) == Some(&'#') {
                j += 1;
            }
            i = skip_string(j, raw, j - start, &mut line);
        } else if ch == 'b' && c.get(i + 1) == Some(&'\'') {
            i += 1; // a byte literal: the quote is handled below
        } else if ch == '\'' {
            if c.get(i + 1) == Some(&'\\') {
                // An escaped char literal: up to the closing quote.
                i += 2;
                while i < c.len() && c[i] != '\'' {
                    i += 1;
                }
                i += 1;
            } else if c.get(i + 2) == Some(&'\'') {
                i += 3;
            } else {
                // A lifetime or label.
                i += 1;
                while i < c.len() && ident_char(c[i]) {
                    i += 1;
                }
            }
        } else if ident_start(ch) {
            let s = i;
            while i < c.len() && ident_char(c[i]) {
                i += 1;
            }
            out.push(Token {
                tok: Tok::Ident(c[s..i].iter().collect()),
                line,
            });
        } else if ch.is_ascii_digit() {
            while i < c.len()
                && (ident_char(c[i])
                    || (c[i] == '.' && c.get(i + 1).is_some_and(|d| d.is_ascii_digit())))
            {
                i += 1;
            }
        } else if ch == ':' && c.get(i + 1) == Some(&':') {
            out.push(Token {
                tok: Tok::PathSep,
                line,
            });
            i += 2;
        } else {
            out.push(Token {
                tok: Tok::Punct(ch),
                line,
            });
            i += 1;
        }
    }
    out
}

/// The tokens without `#[cfg(test)]` items.
fn strip_test_items(t: Vec<Token>) -> Vec<Token> {
    let is_cfg_test = |i: usize| {
        let want = ["#", "[", "cfg", "(", "test", ")", "]"];
        want.iter().enumerate().all(|(k, w)| {
            t.get(i + k).is_some_and(|x| match &x.tok {
                Tok::Ident(s) => s == w,
                Tok::Punct(p) => w.len() == 1 && w.starts_with(*p),
                Tok::PathSep => false,
            })
        })
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        if !is_cfg_test(i) {
            out.push(t[i].clone());
            i += 1;
            continue;
        }
        i += 7;
        // Further attributes of the same item.
        while i < t.len() && t[i].is_punct('#') && t.get(i + 1).is_some_and(|x| x.is_punct('[')) {
            let mut depth = 0;
            loop {
                if t[i].is_punct('[') {
                    depth += 1;
                } else if t[i].is_punct(']') {
                    depth -= 1;
                    if depth == 0 {
                        i += 1;
                        break;
                    }
                }
                i += 1;
            }
        }
        // The item: up to a `;` outside brackets or the end of its first block.
        let mut depth = 0i32;
        while i < t.len() {
            match t[i].tok {
                Tok::Punct('(' | '[' | '{') => depth += 1,
                Tok::Punct(')' | ']') => depth -= 1,
                Tok::Punct('}') => {
                    depth -= 1;
                    if depth == 0 {
                        i += 1;
                        break;
                    }
                }
                Tok::Punct(';') if depth == 0 => {
                    i += 1;
                    break;
                }
                _ => {}
            }
            i += 1;
        }
    }
    out
}

/// One path of a `use` tree, with the name it binds (`None` for a glob).
#[derive(Clone, Debug)]
struct UsePath {
    segs: Vec<String>,
    name: Option<String>,
    public: bool,
    line: usize,
}

/// Parses the use tree at `t[*i]`, appending its paths (relative to `prefix`) to `out`.
fn use_tree(
    t: &[Token],
    i: &mut usize,
    prefix: &[String],
    out: &mut Vec<(Vec<String>, Option<String>)>,
) {
    let mut path = prefix.to_vec();
    while *i < t.len() {
        match &t[*i].tok {
            Tok::PathSep => *i += 1,
            Tok::Ident(s) => {
                path.push(s.clone());
                *i += 1;
                if t.get(*i).is_some_and(|x| x.tok == Tok::PathSep) {
                    *i += 1;
                    continue;
                }
                let mut name = path.last().cloned();
                if t.get(*i).is_some_and(|x| x.is_ident("as")) {
                    name = t.get(*i + 1).and_then(|x| match &x.tok {
                        Tok::Ident(a) if a != "_" => Some(a.clone()),
                        _ => None,
                    });
                    *i += 2;
                }
                if path.last().is_some_and(|s| s == "self") && path.len() > 1 {
                    path.pop();
                    if name.as_deref() == Some("self") {
                        name = path.last().cloned();
                    }
                }
                out.push((path, name));
                return;
            }
            Tok::Punct('*') => {
                *i += 1;
                path.push("*".into());
                out.push((path, None));
                return;
            }
            Tok::Punct('{') => {
                *i += 1;
                while *i < t.len() && !t[*i].is_punct('}') {
                    use_tree(t, i, &path, out);
                    if t.get(*i).is_some_and(|x| x.is_punct(',')) {
                        *i += 1;
                    }
                }
                *i += 1;
                return;
            }
            _ => return,
        }
    }
}

/// One source file: its module path and what its code names.
struct File {
    rel: String,
    module: Vec<String>,
    /// mod.rs (or a top-level module's only file): its children are `module`'s children.
    is_mod: bool,
    uses: Vec<UsePath>,
    /// Paths in code (not in `use`), as written, with their line.
    paths: Vec<(Vec<String>, usize)>,
    /// Identifiers in code, not after `::` or `.`, with their line.
    idents: Vec<(String, usize)>,
}

fn parse_file(rel: &str, src: &str) -> File {
    let parts: Vec<&str> = rel.trim_end_matches(".rs").split('/').collect();
    let is_mod = parts.last() == Some(&"mod");
    let module: Vec<String> = parts
        .iter()
        .filter(|p| **p != "mod")
        .map(|p| p.to_string())
        .collect();
    let t = strip_test_items(lex(src));
    let mut uses = Vec::new();
    let mut paths = Vec::new();
    let mut idents = Vec::new();
    let mut i = 0;
    while i < t.len() {
        if t[i].is_ident("use") {
            // `pub use`, `pub(crate) use`, `pub(super) use`, `pub(in path) use`.
            let public = i >= 1
                && (t[i - 1].is_ident("pub")
                    || (t[i - 1].is_punct(')')
                        && (1..=6).any(|k| i > k && t[i - 1 - k].is_ident("pub"))));
            let line = t[i].line;
            i += 1;
            let mut tree = Vec::new();
            use_tree(&t, &mut i, &[], &mut tree);
            uses.extend(tree.into_iter().map(|(segs, name)| UsePath {
                segs,
                name,
                public,
                line,
            }));
            continue;
        }
        let after_sep = i > 0 && matches!(t[i - 1].tok, Tok::PathSep | Tok::Punct('.'));
        if let Tok::Ident(s) = &t[i].tok {
            if !after_sep {
                if t.get(i + 1).is_some_and(|x| x.tok == Tok::PathSep) {
                    let line = t[i].line;
                    let mut segs = vec![s.clone()];
                    let mut j = i + 1;
                    while t.get(j).is_some_and(|x| x.tok == Tok::PathSep) {
                        match t.get(j + 1).map(|x| &x.tok) {
                            Some(Tok::Ident(n)) => {
                                segs.push(n.clone());
                                j += 2;
                            }
                            _ => break,
                        }
                    }
                    paths.push((segs, line));
                    i = j;
                    continue;
                }
                idents.push((s.clone(), t[i].line));
            }
        }
        i += 1;
    }
    File {
        rel: rel.to_string(),
        is_mod: is_mod || module.len() == 1,
        module,
        uses,
        paths,
        idents,
    }
}

/// The import graph of a set of files (paths relative to src/).
struct Graph {
    files: Vec<File>,
    by_module: BTreeMap<Vec<String>, usize>,
    /// edges[a] = {b: first line in a that imports b}.
    edges: Vec<BTreeMap<usize, usize>>,
    /// What src/ is known to break ([`KNOWN_UPWARD`], [`KNOWN_CIRCLES`]).
    known_upward: &'static [(&'static str, &'static str)],
    known_circles: &'static [&'static [&'static str]],
}

impl Graph {
    fn new(sources: &[(String, String)]) -> Self {
        Self::with_known(sources, &[], &[])
    }

    fn with_known(
        sources: &[(String, String)],
        known_upward: &'static [(&'static str, &'static str)],
        known_circles: &'static [&'static [&'static str]],
    ) -> Self {
        let files: Vec<File> = sources
            .iter()
            .filter(|(rel, _)| rel != "lib.rs" && rel != "main.rs")
            .filter(|(rel, _)| {
                !TEST_ONLY
                    .iter()
                    .any(|m| rel.split(['/', '.']).next() == Some(m))
            })
            .map(|(rel, src)| parse_file(rel, src))
            .collect();
        let by_module = files
            .iter()
            .enumerate()
            .map(|(k, f)| (f.module.clone(), k))
            .collect();
        let mut g = Graph {
            edges: vec![BTreeMap::new(); files.len()],
            files,
            by_module,
            known_upward,
            known_circles,
        };
        for a in 0..g.files.len() {
            let mut found = Vec::new();
            let f = &g.files[a];
            for u in &f.uses {
                let Some(abs) = g.absolute(a, &u.segs) else {
                    continue;
                };
                let own_child = abs.len() > f.module.len() && abs.starts_with(&f.module);
                if f.is_mod && u.public && own_child {
                    continue; // a table-of-contents re-export
                }
                found.extend(g.resolve(&abs, 0).map(|b| (b, u.line)));
            }
            for (segs, line) in &f.paths {
                if let Some(abs) = g.absolute(a, segs) {
                    found.extend(g.resolve(&abs, 0).map(|b| (b, *line)));
                }
            }
            if f.is_mod {
                // Code of a mod.rs naming an item it re-exports from a child.
                let reexported: BTreeMap<&str, Vec<String>> = f
                    .uses
                    .iter()
                    .filter(|u| u.public)
                    .filter_map(|u| Some((u.name.as_deref()?, g.absolute(a, &u.segs)?)))
                    .filter(|(_, abs)| abs.len() > f.module.len() && abs.starts_with(&f.module))
                    .collect();
                for (id, line) in &f.idents {
                    if let Some(abs) = reexported.get(id.as_str()) {
                        found.extend(g.resolve(abs, 0).map(|b| (b, *line)));
                    }
                }
            }
            for (b, line) in found {
                if b != a {
                    let e = g.edges[a].entry(b).or_insert(line);
                    *e = (*e).min(line);
                }
            }
        }
        g
    }

    /// `segs` as written in file `a`, made absolute; None for other crates and local names.
    fn absolute(&self, a: usize, segs: &[String]) -> Option<Vec<String>> {
        let here = &self.files[a].module;
        let (mut base, mut rest): (Vec<String>, &[String]) = match segs.first()?.as_str() {
            "crate" => (vec![], &segs[1..]),
            "self" => (here.clone(), &segs[1..]),
            "super" => {
                let mut base = here.clone();
                let mut rest = segs;
                while rest.first().is_some_and(|s| s == "super") {
                    base.pop();
                    rest = &rest[1..];
                }
                (base, rest)
            }
            first => {
                let mut child = here.clone();
                child.push(first.to_string());
                if !self.by_module.contains_key(&child) {
                    return None;
                }
                (here.clone(), segs)
            }
        };
        while rest.first().is_some_and(|s| s == "self") {
            rest = &rest[1..];
        }
        base.extend(rest.iter().cloned());
        Some(base)
    }

    /// The file an absolute path names, following imports and re-exports; None for the crate
    /// root.
    fn resolve(&self, abs: &[String], depth: usize) -> Option<usize> {
        let k = (0..=abs.len())
            .rev()
            .find(|&k| self.by_module.contains_key(&abs[..k]))?;
        let file = self.by_module[&abs[..k]];
        let rest = &abs[k..];
        let Some(name) = rest.first().filter(|n| *n != "*") else {
            return Some(file);
        };
        if depth < 16 {
            let through = self.files[file]
                .uses
                .iter()
                .find(|u| u.name.as_deref() == Some(name.as_str()))
                .and_then(|u| self.absolute(file, &u.segs));
            if let Some(mut target) = through {
                target.extend(rest[1..].iter().cloned());
                if let Some(b) = self.resolve(&target, depth + 1) {
                    return Some(b);
                }
            }
        }
        Some(file)
    }

    /// Whether a -> b is in [`KNOWN_UPWARD`].
    fn known_upward(&self, a: usize, b: usize) -> bool {
        let (ra, rb) = (&self.files[a].rel, &self.files[b].rel);
        self.known_upward.iter().any(|(x, y)| x == ra && y == rb)
    }

    /// Every problem: an import from a higher layer, a module outside [`LAYERS`], a circle.
    fn problems(&self) -> Vec<String> {
        let rank = |m: &str| LAYERS.iter().position(|l| l.contains(&m));
        let top = |k: usize| self.files[k].module[0].as_str();
        let mut out = Vec::new();
        for (from, to) in self.known_upward {
            let found = (0..self.files.len()).any(|a| {
                self.edges[a].keys().any(|&b| {
                    self.known_upward(a, b)
                        && self.files[a].rel == *from
                        && self.files[b].rel == *to
                })
            });
            if !found {
                out.push(format!(
                    "src/{from} no longer imports src/{to}: remove it from KNOWN_UPWARD"
                ));
            }
        }
        let mut unplaced = BTreeSet::new();
        let mut module_edges: BTreeMap<&str, BTreeMap<&str, (usize, usize)>> = BTreeMap::new();
        for (a, edges) in self.edges.iter().enumerate() {
            if rank(top(a)).is_none() {
                unplaced.insert(top(a));
            }
            for (&b, &line) in edges {
                let (ma, mb) = (top(a), top(b));
                if ma == mb || self.known_upward(a, b) {
                    continue;
                }
                module_edges
                    .entry(ma)
                    .or_default()
                    .entry(mb)
                    .or_insert((a, line));
                if let (Some(ra), Some(rb)) = (rank(ma), rank(mb)) {
                    if rb > ra && !self.known_upward(a, b) {
                        out.push(format!(
                            "upward import: src/{}:{line} ({ma}) imports src/{} ({mb}, a higher layer)",
                            self.files[a].rel, self.files[b].rel
                        ));
                    }
                }
            }
        }
        for f in &self.files {
            let raw = f
                .uses
                .iter()
                .map(|u| (&u.segs, u.line))
                .chain(f.paths.iter().map(|(s, l)| (s, *l)));
            for (segs, line) in raw {
                if segs.first().is_some_and(|s| s == "clap") && f.module[0] != "cli" {
                    out.push(format!("clap outside the cli layer: src/{}:{line}", f.rel));
                }
            }
        }
        for m in unplaced {
            out.push(format!(
                "module `{m}` has no place in LAYERS (and src/lib.rs's docs)"
            ));
        }
        // Circles among files.
        let n = self.files.len();
        let adj: Vec<Vec<usize>> = (0..n)
            .map(|a| {
                let e = self.edges[a].keys();
                e.copied().filter(|&b| !self.known_upward(a, b)).collect()
            })
            .collect();
        let circles = components(n, &adj);
        for known in self.known_circles {
            let left = circles.iter().any(|c| {
                c.iter()
                    .filter(|&&k| known.contains(&self.files[k].rel.as_str()))
                    .count()
                    > 1
            });
            if !left {
                out.push(format!(
                    "no circle is left among {known:?}: remove it from KNOWN_CIRCLES"
                ));
            }
        }
        for scc in circles {
            let known = self
                .known_circles
                .iter()
                .any(|k| scc.iter().all(|&f| k.contains(&self.files[f].rel.as_str())));
            if known {
                continue;
            }
            let mut lines = Vec::new();
            for &a in &scc {
                for (&b, &line) in &self.edges[a] {
                    if scc.contains(&b) {
                        lines.push(format!(
                            "  src/{}:{line} -> src/{}",
                            self.files[a].rel, self.files[b].rel
                        ));
                    }
                }
            }
            out.push(format!("import circle among files:\n{}", lines.join("\n")));
        }
        // Circles among top-level modules.
        let names: Vec<&str> = {
            let mut s: BTreeSet<&str> = BTreeSet::new();
            for k in 0..n {
                s.insert(top(k));
            }
            s.into_iter().collect()
        };
        let index = |m: &str| names.iter().position(|x| *x == m).unwrap();
        let adj: Vec<Vec<usize>> = names
            .iter()
            .map(|m| {
                module_edges
                    .get(m)
                    .map(|e| e.keys().map(|x| index(x)).collect())
                    .unwrap_or_default()
            })
            .collect();
        for scc in components(names.len(), &adj) {
            let mut lines = Vec::new();
            for &a in &scc {
                for (b, &(file, line)) in module_edges.get(names[a]).into_iter().flatten() {
                    if scc.contains(&index(b)) {
                        lines.push(format!(
                            "  {} -> {b} (src/{}:{line})",
                            names[a], self.files[file].rel
                        ));
                    }
                }
            }
            out.push(format!(
                "import circle among modules:\n{}",
                lines.join("\n")
            ));
        }
        out
    }
}

/// The strongly connected components of more than one node (Tarjan's algorithm).
fn components(n: usize, adj: &[Vec<usize>]) -> Vec<Vec<usize>> {
    struct State<'a> {
        adj: &'a [Vec<usize>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on_stack: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        out: Vec<Vec<usize>>,
    }
    fn visit(s: &mut State, v: usize) {
        s.index[v] = Some(s.next);
        s.low[v] = s.next;
        s.next += 1;
        s.stack.push(v);
        s.on_stack[v] = true;
        for k in 0..s.adj[v].len() {
            let w = s.adj[v][k];
            match s.index[w] {
                None => {
                    visit(s, w);
                    s.low[v] = s.low[v].min(s.low[w]);
                }
                Some(iw) if s.on_stack[w] => s.low[v] = s.low[v].min(iw),
                _ => {}
            }
        }
        if Some(s.low[v]) == s.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on_stack[w] = false;
                comp.push(w);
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
        adj,
        index: vec![None; n],
        low: vec![0; n],
        on_stack: vec![false; n],
        stack: Vec::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in 0..n {
        if s.index[v].is_none() {
            visit(&mut s, v);
        }
    }
    s.out
}

/// Every .rs file under `dir`, as (path relative to `dir` with `/`, text).
fn sources(dir: &Path) -> Vec<(String, String)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(root, &p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(root).unwrap();
                let rel: Vec<_> = rel
                    .iter()
                    .map(|s| s.to_string_lossy().into_owned())
                    .collect();
                out.push((rel.join("/"), std::fs::read_to_string(&p).unwrap()));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out
}

fn src_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn no_upward_import_and_no_import_circle() {
    let graph = Graph::with_known(&sources(&src_dir()), KNOWN_UPWARD, KNOWN_CIRCLES);
    let problems = graph.problems();
    assert!(
        problems.is_empty(),
        "{} problem(s) in src/'s imports (rules: tests/architecture.rs):\n{}",
        problems.len(),
        problems.join("\n")
    );
}

#[test]
fn the_layers_are_those_of_the_crate_docs() {
    let lib = std::fs::read_to_string(src_dir().join("lib.rs")).unwrap();
    let docs: String = lib
        .lines()
        .filter_map(|l| l.strip_prefix("//!"))
        .collect::<Vec<_>>()
        .join(" ");
    let start = docs
        .find("Layers")
        .expect("src/lib.rs's docs name the layers");
    let end = start
        + docs[start..]
            .find("Unit tests")
            .expect("... up to \"Unit tests\"");
    let declared: BTreeSet<String> = lib
        .lines()
        .filter_map(|l| {
            let l = l.trim().trim_start_matches("pub ");
            l.strip_prefix("mod ")?
                .strip_suffix(';')
                .map(str::to_string)
        })
        .filter(|m| !TEST_ONLY.contains(&m.as_str()))
        .collect();
    // The modules in the order the docs name them: `name` or [`name`].
    let named: Vec<String> = docs[start..end]
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|w| declared.contains(*w))
        .map(str::to_string)
        .collect();
    let ours: Vec<String> = LAYERS
        .iter()
        .flat_map(|l| l.iter())
        .map(|s| s.to_string())
        .collect();
    assert_eq!(
        named, ours,
        "src/lib.rs's docs and LAYERS disagree on the order"
    );
    let listed: BTreeSet<String> = ours.into_iter().collect();
    assert_eq!(declared, listed, "every module of src/lib.rs has a layer");
}

fn graph_of(files: &[(&str, &str)]) -> Graph {
    let owned: Vec<(String, String)> = files
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    Graph::new(&owned)
}

#[test]
fn the_checker_finds_a_circle_through_a_parent_and_a_reexport() {
    // b.rs names a.rs's item through mod.rs's re-export; a.rs uses an item of mod.rs, which
    // uses b.rs: a -> mod -> b -> a.
    let g = graph_of(&[
        ("fitting/mod.rs", "pub mod a;\npub mod b;\npub use a::Item;\npub struct Top(b::Other);"),
        ("fitting/a.rs", "use super::Top;\npub struct Item;"),
        ("fitting/b.rs", "// use super::Top;\n/* crate::cli */ pub struct Other(super::Item);\nconst S: &str = \"crate::cli::x\";"),
    ]);
    let p = g.problems();
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].contains("src/fitting/a.rs:1 -> src/fitting/mod.rs"),
        "{p:?}"
    );
    assert!(
        p[0].contains("src/fitting/b.rs:2 -> src/fitting/a.rs"),
        "{p:?}"
    );
    assert!(
        p[0].contains("src/fitting/mod.rs:4 -> src/fitting/b.rs"),
        "{p:?}"
    );
}

#[test]
fn the_checker_finds_an_upward_import_and_ignores_unit_tests() {
    let g = graph_of(&[
        ("physics/mod.rs", "pub mod scheme;\n"),
        (
            "physics/scheme.rs",
            "#[derive(clap::ValueEnum)]\npub enum K {}\nfn f() -> usize { crate::cli::N }\n\
             #[cfg(test)]\nmod tests { use crate::simulation::run; }",
        ),
        (
            "cli/mod.rs",
            "pub const N: usize = 1;\nuse crate::physics::scheme::K;",
        ),
        ("simulation.rs", "pub fn run() {}"),
    ]);
    let p = g.problems();
    assert_eq!(p.len(), 4, "{p:?}");
    assert!(
        p[0].starts_with("upward import: src/physics/scheme.rs:3 (physics) imports src/cli/mod.rs"),
        "{p:?}"
    );
    assert_eq!(
        p[1], "clap outside the cli layer: src/physics/scheme.rs:1",
        "{p:?}"
    );
    assert!(p[2].starts_with("import circle among files:"), "{p:?}");
    assert!(
        p[3].contains("physics -> cli") && p[3].contains("cli -> physics"),
        "{p:?}"
    );
}

#[test]
fn a_table_of_contents_is_no_import() {
    // mod.rs re-exports its children, which use each other in one direction only.
    let g = graph_of(&[
        (
            "io/mod.rs",
            "pub mod a;\npub mod b;\npub use a::{A, self as aa};\npub use b::B;",
        ),
        ("io/a.rs", "pub struct A;"),
        ("io/b.rs", "use super::A;\npub struct B(A);"),
    ]);
    assert_eq!(g.problems(), Vec::<String>::new());
    let b = g.by_module[&vec!["io".to_string(), "b".to_string()]];
    let a = g.by_module[&vec!["io".to_string(), "a".to_string()]];
    assert_eq!(g.edges[b].keys().copied().collect::<Vec<_>>(), vec![a]);
}
