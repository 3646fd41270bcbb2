//! The import graph between the files of one crate, for the tidy tests: which file uses which.
//!
//! A file is a module (`src/a/b.rs` and `src/a/b/mod.rs` are `a::b`, `lib.rs` and `main.rs`
//! the root). Every path in the file's non-test code that names something of the crate
//! (`crate::…`, `super::…`, `self::…`, or a child module's name) is resolved to the file that
//! *defines* the item: a name a file only re-exports (`pub use child::X`, or any `use`, which
//! descendants see too) is followed on to where it is defined, so importing through a facade
//! is an arrow to the facade (it re-exports) and from the facade on to the definition, not a
//! circle. `mod child;` declarations are not arrows. Test code (`#[cfg(test)]` items and the
//! files declared under it) is left out: a test module using `super::*` is no design arrow.
//!
//! This is a text scan, not a compiler: comments and string literals are blanked first, and
//! macro-generated paths are invisible. It is exact enough for this workspace, which its own
//! tests check on small trees.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module path inside the crate (`[]` is the crate root).
pub type ModPath = Vec<String>;

/// One crate's files and the arrows between them.
#[derive(Debug, Default)]
pub struct Graph {
    /// File of each module, relative to the crate's `src/`.
    pub files: BTreeMap<ModPath, PathBuf>,
    /// `from → {to}`: `from` uses an item defined in (or the module itself of) `to`.
    pub edges: BTreeMap<ModPath, BTreeSet<ModPath>>,
}

/// What one file says, after blanking comments and strings and removing test code.
#[derive(Debug, Default)]
struct FileText {
    /// `use` declarations: `(visible name, full path as written)`; `*` for globs.
    uses: Vec<(String, Vec<String>)>,
    /// Other paths in the code that start with `crate`, `super` or `self`.
    paths: Vec<Vec<String>>,
    /// Names this file defines (functions, types, constants, modules, macros).
    defines: BTreeSet<String>,
    /// Child modules declared under `#[cfg(test)]` (their files are test code).
    test_children: BTreeSet<String>,
}

/// Builds the graph of the crate whose sources are under `src`.
pub fn graph(src: &Path) -> Graph {
    let mut files = BTreeMap::new();
    collect(src, src, &mut files);
    let texts: BTreeMap<ModPath, FileText> = files
        .iter()
        .map(|(m, f)| {
            let text = std::fs::read_to_string(src.join(f))
                .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            (m.clone(), parse(&text))
        })
        .collect();
    // Files declared under #[cfg(test)], and everything below them, are test code.
    let test_roots: Vec<ModPath> = texts
        .iter()
        .flat_map(|(m, t)| {
            t.test_children.iter().map(move |c| {
                let mut p = m.clone();
                p.push(c.clone());
                p
            })
        })
        .collect();
    let files: BTreeMap<ModPath, PathBuf> = files
        .into_iter()
        .filter(|(m, _)| !test_roots.iter().any(|r| m.starts_with(r)))
        .collect();
    let mut edges: BTreeMap<ModPath, BTreeSet<ModPath>> = BTreeMap::new();
    for module in files.keys() {
        let text = &texts[module];
        let mut targets = BTreeSet::new();
        let written = text
            .uses
            .iter()
            .map(|(_, p)| p)
            .chain(&text.paths)
            .cloned()
            .collect::<Vec<_>>();
        for path in written {
            let Some(abs) = absolute(module, &path, &files) else {
                continue;
            };
            if let Some(to) = resolve(&abs, &files, &texts, 0) {
                if &to != module && files.contains_key(&to) {
                    targets.insert(to);
                }
            }
        }
        edges.insert(module.clone(), targets);
    }
    Graph { files, edges }
}

/// Every `.rs` file under `dir` as a module path relative to `src`.
fn collect(src: &Path, dir: &Path, out: &mut BTreeMap<ModPath, PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect(src, &p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            let rel = p.strip_prefix(src).unwrap().to_path_buf();
            let mut segs: Vec<String> = rel
                .with_extension("")
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            let last = segs.last().map(String::as_str);
            if matches!(last, Some("mod"))
                || (segs.len() == 1 && matches!(last, Some("lib" | "main")))
            {
                segs.pop();
            }
            // A binary's extra roots (src/bin/*.rs) are crates of their own: skipped.
            if segs.first().is_some_and(|s| s == "bin") {
                continue;
            }
            out.insert(segs, rel);
        }
    }
}

/// `path` as written in `module`, made absolute; `None` for paths outside the crate.
fn absolute(
    module: &ModPath,
    path: &[String],
    files: &BTreeMap<ModPath, PathBuf>,
) -> Option<ModPath> {
    let mut at = module.clone();
    let mut rest = path;
    match path.first().map(String::as_str) {
        Some("crate") => {
            at.clear();
            rest = &path[1..];
        }
        Some("self") => rest = &path[1..],
        Some("super") => {
            while rest.first().is_some_and(|s| s == "super") {
                at.pop()?;
                rest = &rest[1..];
            }
        }
        Some(first) => {
            // A child module's name (2018 paths are relative to the current module).
            let mut child = module.clone();
            child.push(first.to_string());
            if !files.contains_key(&child) {
                return None;
            }
        }
        None => return None,
    }
    at.extend(rest.iter().cloned());
    Some(at)
}

/// The file that defines what the absolute path `abs` names.
fn resolve(
    abs: &ModPath,
    files: &BTreeMap<ModPath, PathBuf>,
    texts: &BTreeMap<ModPath, FileText>,
    depth: usize,
) -> Option<ModPath> {
    if depth > 16 {
        return None;
    }
    // The deepest file module on the path.
    let mut n = abs.len();
    while n > 0 && !files.contains_key(&abs[..n].to_vec()) {
        n -= 1;
    }
    let file: ModPath = abs[..n].to_vec();
    let rest = &abs[n..];
    let Some(name) = rest.first() else {
        return Some(file);
    };
    if name == "*" {
        return Some(file);
    }
    let text = texts.get(&file)?;
    if text.defines.contains(name) {
        return Some(file);
    }
    // A name the file imports: follow it to where it is defined.
    for (visible, target) in &text.uses {
        if visible == name {
            let mut next = absolute(&file, target, files)?;
            next.extend(rest[1..].iter().cloned());
            return resolve(&next, files, texts, depth + 1).or(Some(file));
        }
    }
    for (visible, target) in &text.uses {
        if visible == "*" {
            let Some(mut next) = absolute(&file, &target[..target.len() - 1], files) else {
                continue;
            };
            next.extend(rest.iter().cloned());
            if let Some(to) = resolve(&next, files, texts, depth + 1) {
                if texts.get(&to).is_some_and(|t| t.defines.contains(name)) {
                    return Some(to);
                }
            }
        }
    }
    Some(file)
}

/// Blanks comments, string and character literals (keeping line structure).
fn blank(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && b.get(i + 1) == Some(&b'*') {
            let mut level = 0;
            while i < b.len() {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    level += 1;
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    level -= 1;
                    i += 2;
                    if level == 0 {
                        break;
                    }
                } else {
                    if b[i] == b'\n' {
                        out.push('\n');
                    }
                    i += 1;
                }
            }
        } else if c == b'r' && matches!(b.get(i + 1), Some(b'"' | b'#')) && !ident_before(b, i) {
            // Raw string r"…" or r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push('r');
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= b.len() {
                    break;
                }
                if b[j] == b'"' && (0..hashes).all(|h| b.get(j + 1 + h) == Some(&b'#')) {
                    j += 1 + hashes;
                    break;
                }
                if b[j] == b'\n' {
                    out.push('\n');
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j;
        } else if c == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                if b.get(i) == Some(&b'\n') {
                    out.push('\n');
                }
                i += 1;
            }
            out.push_str("\"\"");
            i += 1;
        } else if c == b'\'' {
            // A character literal ('a', '\n', '\u{..}'), not a lifetime ('a).
            let close = if b.get(i + 1) == Some(&b'\\') {
                (i + 2..b.len().min(i + 12)).find(|&j| b[j] == b'\'')
            } else {
                let ch_len = text[i + 1..].chars().next().map_or(1, char::len_utf8);
                (b.get(i + 1 + ch_len) == Some(&b'\'')).then_some(i + 1 + ch_len)
            };
            match close {
                Some(j) => {
                    out.push_str("' '");
                    i = j + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            let ch = text[i..].chars().next().unwrap();
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    out
}

fn ident_before(b: &[u8], i: usize) -> bool {
    i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')
}

/// Removes `#[cfg(test)]` items (a braced block or one `…;` item), noting test child modules.
fn strip_tests(text: &str, test_children: &mut BTreeSet<String>) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let item = &rest[at + "#[cfg(test)]".len()..];
        let brace = item.find('{');
        let semi = item.find(';');
        let end = match (brace, semi) {
            (Some(b), Some(s)) if s < b => s + 1,
            (None, Some(s)) => s + 1,
            (Some(b), _) => matching_brace(item, b).map_or(item.len(), |e| e + 1),
            (None, None) => item.len(),
        };
        // `#[cfg(test)] mod name;`: the child's file is test code.
        let head = item[..end].trim().trim_end_matches(';');
        if let Some(name) = head
            .trim_start_matches("pub(crate) ")
            .trim_start_matches("pub(super) ")
            .trim_start_matches("pub ")
            .strip_prefix("mod ")
            .filter(|n| n.chars().all(is_ident))
        {
            test_children.insert(name.trim().to_string());
        }
        rest = &item[end..];
    }
    out.push_str(rest);
    out
}

/// The index of the `}` closing the `{` at `open`.
fn matching_brace(text: &str, open: usize) -> Option<usize> {
    let mut depth = 0usize;
    for (i, c) in text[open..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return Some(open + i);
                }
            }
            _ => {}
        }
    }
    None
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Expands a use tree (`a::{b, c::d as e, f::*}`) into `(visible name, path)` pairs.
fn expand_use(prefix: &[String], tree: &str, out: &mut Vec<(String, Vec<String>)>) {
    let tree = tree.trim();
    if tree.is_empty() {
        return;
    }
    // Split the top level at `::{` if a brace group follows the prefix.
    if let Some(open) = tree.find('{') {
        let head = tree[..open].trim().trim_end_matches("::");
        let mut base = prefix.to_vec();
        base.extend(
            head.split("::")
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(String::from),
        );
        let close = matching_brace(tree, open).unwrap_or(tree.len() - 1);
        let inner = &tree[open + 1..close];
        let mut depth = 0;
        let mut start = 0;
        for (i, c) in inner.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    expand_use(&base, &inner[start..i], out);
                    start = i + 1;
                }
                _ => {}
            }
        }
        expand_use(&base, &inner[start..], out);
        return;
    }
    let (path, alias) = match tree.split_once(" as ") {
        Some((p, a)) => (p.trim(), Some(a.trim())),
        None => (tree, None),
    };
    let mut full = prefix.to_vec();
    full.extend(path.split("::").map(str::trim).map(String::from));
    let last = full.last().cloned().unwrap_or_default();
    if last == "self" {
        full.pop();
    }
    let visible = match alias {
        Some(a) => a.to_string(),
        None => full.last().cloned().unwrap_or_default(),
    };
    if visible != "_" {
        out.push((if last == "*" { "*".into() } else { visible }, full));
    }
}

fn parse(text: &str) -> FileText {
    let mut t = FileText::default();
    let code = strip_tests(&blank(text), &mut t.test_children);
    // `use` declarations (at any visibility).
    let mut i = 0;
    let bytes = code.as_bytes();
    let mut uses_spans = Vec::new();
    while let Some(off) = code[i..].find("use ") {
        let at = i + off;
        i = at + 4;
        if at > 0 && is_ident(code[..at].chars().next_back().unwrap()) {
            continue;
        }
        // Only at the start of an item: after `;`, `{`, `}`, `]` (attributes) or visibility.
        let before = code[..at].trim_end();
        let ok = before.is_empty()
            || before.ends_with([';', '{', '}', ']'])
            || before.ends_with("pub")
            || before.ends_with(')')
                && before.rfind("pub(").is_some_and(|p| {
                    code[p..at]
                        .find(')')
                        .is_some_and(|c| p + c + 1 == before.len())
                });
        if !ok {
            continue;
        }
        let Some(end) = code[at..].find(';') else {
            break;
        };
        let tree = &code[at + 4..at + end];
        expand_use(&[], tree, &mut t.uses);
        uses_spans.push((at, at + end));
        i = at + end;
    }
    let _ = bytes;
    // Other paths starting with crate/super/self.
    let mut rest_code = String::with_capacity(code.len());
    let mut last = 0;
    for (s, e) in &uses_spans {
        rest_code.push_str(&code[last..*s]);
        last = *e;
    }
    rest_code.push_str(&code[last..]);
    for start in ["crate::", "super::", "self::"] {
        let mut i = 0;
        while let Some(off) = rest_code[i..].find(start) {
            let at = i + off;
            i = at + start.len();
            if at > 0 && is_ident(rest_code[..at].chars().next_back().unwrap()) {
                continue;
            }
            if at >= 2 && &rest_code[at - 2..at] == "::" {
                continue;
            }
            let segs: Vec<String> = rest_code[at..]
                .split("::")
                .map(|s| s.chars().take_while(|c| is_ident(*c)).collect::<String>())
                .scan(true, |go, s| {
                    if !*go || s.is_empty() {
                        return None;
                    }
                    Some(s)
                })
                .collect();
            // Stop at the first segment that was cut short (followed by something else).
            let mut path = Vec::new();
            let mut pos = at;
            for s in segs {
                pos += s.len();
                path.push(s);
                if !rest_code[pos..].starts_with("::") {
                    break;
                }
                pos += 2;
            }
            t.paths.push(path);
        }
    }
    // Definitions.
    let words: Vec<&str> = code
        .split(|c: char| !is_ident(c) && c != '!')
        .filter(|w| !w.is_empty())
        .collect();
    for w in words.windows(2) {
        if matches!(
            w[0],
            "fn" | "struct" | "enum" | "trait" | "type" | "const" | "static" | "mod" | "union"
        ) || w[0] == "macro_rules!"
        {
            t.defines.insert(w[1].trim_end_matches('!').to_string());
        }
    }
    t
}

/// Whether `to` is an ancestor of `from` (`a` of `a::b::c`, the crate root of every file).
fn is_upward(from: &ModPath, to: &ModPath) -> bool {
    from.len() > to.len() && from.starts_with(to)
}

/// Every circle of files, as strongly connected components of more than one file, over the
/// arrows that do not point to an ancestor: a module that contains a file and re-exports it
/// (a facade) while the file uses the module's own items is a floor reaching back up, which
/// [`upward`] lists, not a circle between equals.
pub fn cycles(g: &Graph) -> Vec<Vec<ModPath>> {
    // Tarjan's algorithm, iteratively simple enough for a few hundred files recursively.
    struct State<'a> {
        g: &'a Graph,
        index: BTreeMap<ModPath, usize>,
        low: BTreeMap<ModPath, usize>,
        stack: Vec<ModPath>,
        on: BTreeSet<ModPath>,
        next: usize,
        out: Vec<Vec<ModPath>>,
    }
    fn visit(s: &mut State, v: &ModPath) {
        s.index.insert(v.clone(), s.next);
        s.low.insert(v.clone(), s.next);
        s.next += 1;
        s.stack.push(v.clone());
        s.on.insert(v.clone());
        let succ: Vec<ModPath> =
            s.g.edges
                .get(v)
                .into_iter()
                .flatten()
                .filter(|w| !is_upward(v, w))
                .cloned()
                .collect();
        for w in succ {
            if !s.index.contains_key(&w) {
                visit(s, &w);
                let lw = s.low[&w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on.contains(&w) {
                let iw = s.index[&w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on.remove(&w);
                let done = &w == v;
                comp.push(w);
                if done {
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
        g,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in g.files.keys() {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

/// Arrows from a file to one of its own ancestors (`a::b::c` using something `a` defines):
/// the code of a floor reaching back up to the floor that contains it.
pub fn upward(g: &Graph) -> Vec<(ModPath, ModPath)> {
    g.edges
        .iter()
        .flat_map(|(from, tos)| {
            tos.iter()
                .filter(|to| is_upward(from, to))
                .map(move |to| (from.clone(), to.clone()))
        })
        .collect()
}

/// `a::b` for a module path, `crate` for the root.
pub fn show(m: &ModPath) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(files: &[(&str, &str)]) -> (tempfile::TempDir, Graph) {
        let dir = tempfile::tempdir().unwrap();
        for (path, text) in files {
            let p = dir.path().join(path);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        }
        let g = graph(dir.path());
        (dir, g)
    }

    fn m(s: &str) -> ModPath {
        s.split("::")
            .filter(|x| !x.is_empty())
            .map(String::from)
            .collect()
    }

    #[test]
    fn a_circle_through_two_files_is_found() {
        let (_d, g) = tree(&[
            ("lib.rs", "mod a;\nmod b;\n"),
            ("a.rs", "use crate::b::B;\npub struct A;\n"),
            ("b.rs", "pub struct B;\nfn f() -> crate::a::A { todo!() }\n"),
        ]);
        assert_eq!(cycles(&g), vec![vec![m("a"), m("b")]]);
    }

    #[test]
    fn a_facade_that_re_exports_is_no_circle() {
        // a/mod.rs re-exports b and c; b uses c's item through the facade.
        let (_d, g) = tree(&[
            ("lib.rs", "pub mod a;\n"),
            (
                "a/mod.rs",
                "mod b;\nmod c;\npub use b::B;\npub use c::{C, D as E};\n",
            ),
            (
                "a/b.rs",
                "use super::C;\n// use super::Nothing;\npub struct B(C);\n",
            ),
            (
                "a/c.rs",
                "/// crate::a::b::B in a comment\npub struct C;\npub struct D;\n",
            ),
        ]);
        assert!(cycles(&g).is_empty(), "{:?}", g.edges);
        assert!(g.edges[&m("a::b")].contains(&m("a::c")));
        assert!(!g.edges[&m("a::c")].contains(&m("a::b")));
        assert!(upward(&g).is_empty());
    }

    #[test]
    fn using_what_a_parent_defines_is_upward_and_tests_do_not_count() {
        let (_d, g) = tree(&[
            ("lib.rs", "pub mod a;\n"),
            (
                "a/mod.rs",
                "mod b;\npub use b::B;\npub const N: usize = 3;\n#[cfg(test)]\nmod t;\n",
            ),
            (
                "a/b.rs",
                "pub struct B([u8; super::N]);\n#[cfg(test)]\nmod tests {\n    use crate::a::t::X;\n}\n",
            ),
            ("a/t.rs", "use super::b::B;\npub struct X;\n"),
        ]);
        assert!(cycles(&g).is_empty(), "an upward arrow is no circle");
        assert_eq!(upward(&g), vec![(m("a::b"), m("a"))]);
        assert!(!g.files.contains_key(&m("a::t")), "a test-only file");
    }

    #[test]
    fn globs_resolve_to_the_defining_file() {
        let (_d, g) = tree(&[
            ("lib.rs", "mod p;\nmod q;\nmod r;\n"),
            ("p.rs", "pub use crate::q::*;\n"),
            ("q.rs", "pub fn f() {}\n"),
            (
                "r.rs",
                "fn g() { crate::p::f(); let s = \"crate::r::g\"; }\n",
            ),
        ]);
        assert!(g.edges[&m("r")].contains(&m("q")));
        assert!(!g.edges[&m("r")].contains(&m("p")));
    }
}
