//! The crate's files import each other without a cycle, so each layer can be read (and changed)
//! knowing only the ones beneath it: contact model and pair search → scene → core → guards and
//! adapters → runner → verify → reports → CLI.
//!
//! The graph is read from the source text: every `use` path and every `crate::…`/`super::…`
//! path outside comments is an arrow to the deepest file it names (`crate::scene::setup::Setup`
//! → src/scene/setup.rs, `crate::scene::Setup` → src/scene/mod.rs, which re-exports it and so
//! points on to setup.rs). In-file test modules are left out: a test of the stable-step estimate
//! may drive the core that sits above it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module path (`["scene", "setup"]`) for each source file.
fn files(dir: &Path, prefix: &[String], out: &mut BTreeMap<Vec<String>, PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("src/ is readable")
        .map(|e| e.expect("entry").path())
        .collect();
    entries.sort();
    for p in entries {
        let stem = p.file_stem().unwrap().to_string_lossy().to_string();
        if p.is_dir() {
            let mut next = prefix.to_vec();
            next.push(stem);
            files(&p, &next, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            let mut m = prefix.to_vec();
            if !matches!(stem.as_str(), "mod" | "lib" | "main") {
                m.push(stem);
            }
            out.insert(m, p);
        }
    }
}

/// `a::b::{c, d::{e, f}}` → `a::b::c`, `a::b::d::e`, `a::b::d::f`.
fn expand(path: &str) -> Vec<String> {
    let path = path.trim();
    let Some(open) = path.find('{') else {
        return vec![path.to_string()];
    };
    let head = path[..open].trim_end_matches("::").trim();
    let Some(close) = path.rfind('}').filter(|&c| c > open) else {
        return Vec::new();
    };
    let body = &path[open + 1..close];
    let (mut parts, mut depth, mut cur) = (Vec::new(), 0, String::new());
    for ch in body.chars() {
        match ch {
            '{' => depth += 1,
            '}' => depth -= 1,
            _ => {}
        }
        if ch == ',' && depth == 0 {
            parts.push(std::mem::take(&mut cur));
        } else {
            cur.push(ch);
        }
    }
    parts.push(cur);
    parts
        .iter()
        .filter(|p| !p.trim().is_empty())
        .flat_map(|p| expand(&format!("{head}::{}", p.trim())))
        .collect()
}

fn strip_comments(src: &str) -> String {
    src.lines()
        .map(|l| l.find("//").map_or(l, |i| &l[..i]))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every path the file names: `use` items, and `crate::`/`super::` paths in code.
fn paths(src: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut offset = 0;
    for line in src.split_inclusive('\n') {
        let t = line.trim_start();
        let item = ["use ", "pub use ", "pub(crate) use ", "pub(super) use "]
            .iter()
            .find_map(|k| t.strip_prefix(k));
        if let Some(item) = item {
            let at = offset + (line.len() - t.len()) + (t.len() - item.len());
            if let Some(end) = src[at..].find(';') {
                out.extend(expand(&src[at..at + end]));
            }
        }
        offset += line.len();
    }
    let bytes = src.as_bytes();
    for start in ["crate::", "super::"] {
        let mut from = 0;
        while let Some(i) = src[from..].find(start) {
            let at = from + i;
            from = at + start.len();
            if at > 0 && (bytes[at - 1].is_ascii_alphanumeric() || b"_:".contains(&bytes[at - 1])) {
                continue;
            }
            let end = src[at..]
                .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                .map_or(src.len(), |e| at + e);
            out.push(src[at..end].trim_end_matches(':').to_string());
        }
    }
    out
}

/// The file a path inside module `me` (file `is_parent`: a mod.rs or lib.rs) points to.
fn target(
    me: &[String],
    is_parent: bool,
    path: &str,
    mods: &BTreeMap<Vec<String>, PathBuf>,
) -> Option<Vec<String>> {
    let parts: Vec<String> = path
        .split("::")
        .map(|p| p.split(" as ").next().unwrap().trim().to_string())
        .filter(|p| !p.is_empty())
        .collect();
    let first = parts.first()?;
    let abs: Vec<String> = match first.as_str() {
        "crate" => parts[1..].to_vec(),
        "self" => [me, &parts[1..]].concat(),
        "super" => {
            let mut base = me.to_vec();
            let mut rest = &parts[..];
            while rest.first().is_some_and(|p| p == "super") {
                base.pop();
                rest = &rest[1..];
            }
            [base, rest.to_vec()].concat()
        }
        // A child module named by a parent file (`pub use setup::Setup` in scene/mod.rs).
        _ if is_parent => [me, &parts[..]].concat(),
        _ => return None,
    };
    (1..=abs.len())
        .rev()
        .map(|k| abs[..k].to_vec())
        .find(|m| mods.contains_key(m))
}

#[test]
fn the_source_files_import_each_other_without_a_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut mods = BTreeMap::new();
    files(&src, &[], &mut mods);
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (m, p) in &mods {
        let text = std::fs::read_to_string(p).expect("readable");
        let code = strip_comments(text.split("#[cfg(test)]").next().unwrap());
        let parent = p
            .file_stem()
            .is_some_and(|s| s == "mod" || s == "lib" || s == "main");
        let to: BTreeSet<Vec<String>> = paths(&code)
            .iter()
            .filter_map(|q| target(m, parent, q, &mods))
            .filter(|t| t != m)
            .collect();
        edges.insert(m.clone(), to);
    }
    // Depth-first search; a grey node met again closes a cycle.
    fn visit(
        n: &Vec<String>,
        edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        colour: &mut BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
        cycles: &mut Vec<String>,
    ) {
        colour.insert(n.clone(), 1);
        stack.push(n.clone());
        for t in &edges[n] {
            match colour.get(t).copied().unwrap_or(0) {
                0 => visit(t, edges, colour, stack, cycles),
                1 => {
                    let from = stack.iter().position(|s| s == t).unwrap();
                    let names: Vec<String> = stack[from..]
                        .iter()
                        .chain([t])
                        .map(|m| format!("crate::{}", m.join("::")))
                        .collect();
                    cycles.push(names.join(" → "));
                }
                _ => {}
            }
        }
        stack.pop();
        colour.insert(n.clone(), 2);
    }
    let (mut colour, mut cycles) = (BTreeMap::new(), Vec::new());
    for n in edges.keys() {
        if colour.get(n).copied().unwrap_or(0) == 0 {
            visit(n, &edges, &mut colour, &mut Vec::new(), &mut cycles);
        }
    }
    let arrows: usize = edges.values().map(|t| t.len()).sum();
    assert!(
        mods.len() > 50 && arrows > 150,
        "the graph was read: {} files, {arrows} arrows",
        mods.len()
    );
    assert!(
        cycles.is_empty(),
        "import cycles among src/ files:\n  {}",
        cycles.join("\n  ")
    );
}
