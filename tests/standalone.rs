//! The repository stands alone: a clone of it must explain itself. No source, test, case,
//! benchmark or document may cite files that live outside it (the workspace's notes on the
//! cases, the engines and style, or its shared folder: see `forbidden`); the cases and the
//! engine notes are `docs/cases.md` and `docs/engines.md`. And every `docs/*.md` link in README.md and docs/*.md must point at a file
//! that exists, and at a heading of it when the link names one.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Citations of files outside the repository. Built from parts so that this file does not cite
/// them itself.
fn forbidden() -> Vec<String> {
    let mut words: Vec<String> = ["CASES", "ENGINES", "STYLE"]
        .iter()
        .map(|n| format!("{n}.md"))
        .collect();
    words.push(format!("..{}shared", '/'));
    words
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every text file under `dir` (recursively), sorted.
fn files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = entries.filter_map(|e| e.ok()).map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            files_under(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn relative(p: &Path) -> String {
    p.strip_prefix(root())
        .unwrap_or(p)
        .to_string_lossy()
        .replace('\\', "/")
}

#[test]
fn no_file_cites_what_is_outside_the_repository() {
    let mut files = Vec::new();
    for dir in [
        "src",
        "tests",
        "cases",
        "benches",
        "docs",
        ".ci",
        "yade_scripts",
        "liggghts_inputs",
    ] {
        files_under(&root().join(dir), &mut files);
    }
    files.push(root().join("README.md"));
    let this = root().join(file!());
    let forbidden = forbidden();
    let mut found = Vec::new();
    for f in &files {
        if f == &this || f.ends_with("tests/standalone.rs") {
            continue;
        }
        let Ok(text) = std::fs::read_to_string(f) else {
            continue; // binary files (images) cite nothing
        };
        let name = relative(f);
        for (i, line) in text.lines().enumerate() {
            if !forbidden.iter().any(|w| line.contains(w.as_str())) {
                continue;
            }
            found.push(format!("{name}:{}: {}", i + 1, line.trim()));
        }
    }
    assert!(
        found.is_empty(),
        "files outside the repository are cited; point to docs/cases.md, docs/engines.md or a \
         README section instead:\n{}",
        found.join("\n")
    );
}

/// GitHub's anchor for a heading: lower case, punctuation dropped, spaces as hyphens.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of a Markdown file's headings (outside code fences), with GitHub's `-1`, `-2`
/// suffixes for repeated headings, and its explicit `<a id>` anchors.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        // Explicit anchors: `<a id="name"></a>`.
        let mut rest = line;
        while let Some(k) = rest.find("<a id=\"") {
            let after = &rest[k + 7..];
            let Some(end) = after.find('"') else { break };
            out.insert(after[..end].to_string());
            rest = &after[end..];
        }
        if !line.starts_with('#') {
            continue;
        }
        let heading = line.trim_start_matches('#');
        if !heading.starts_with(' ') {
            continue;
        }
        let base = slug(heading);
        let mut a = base.clone();
        let mut n = 0;
        while out.contains(&a) {
            n += 1;
            a = format!("{base}-{n}");
        }
        out.insert(a);
    }
    out
}

/// The targets of inline Markdown links `](target)` in a text, with their line numbers.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(k) = rest.find("](") {
            let after = &rest[k + 2..];
            let Some(end) = after.find(')') else { break };
            out.push((i + 1, after[..end].to_string()));
            rest = &after[end..];
        }
    }
    out
}

#[test]
fn every_docs_link_points_at_a_file_and_heading_that_exist() {
    let mut sources = vec![root().join("README.md")];
    let mut docs = Vec::new();
    files_under(&root().join("docs"), &mut docs);
    sources.extend(
        docs.into_iter()
            .filter(|p| p.extension().is_some_and(|e| e == "md")),
    );
    let mut broken = Vec::new();
    let mut checked = 0;
    for src in &sources {
        let text = std::fs::read_to_string(src).unwrap();
        let dir = src.parent().unwrap();
        for (line, target) in link_targets(&text) {
            if target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            let (file, anchor) = match target.split_once('#') {
                Some((f, a)) => (f, Some(a)),
                None => (target.as_str(), None),
            };
            let path = if file.is_empty() {
                src.clone()
            } else {
                dir.join(file)
            };
            // Links into docs/*.md and into the README (its own anchors included).
            let rel = relative(&path.canonicalize().unwrap_or(path.clone()));
            let in_docs = rel.starts_with("docs/") && rel.ends_with(".md");
            let to_readme = rel == "README.md";
            if !in_docs && !to_readme {
                continue;
            }
            checked += 1;
            let at = format!("{}:{line}: ({target})", relative(src));
            let Ok(body) = std::fs::read_to_string(&path) else {
                broken.push(format!("{at}: no file {rel}"));
                continue;
            };
            if let Some(a) = anchor {
                if !anchors(&body).contains(a) {
                    broken.push(format!("{at}: {rel} has no heading #{a}"));
                }
            }
        }
    }
    assert!(
        checked > 10,
        "only {checked} docs links found: is the parser broken?"
    );
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn the_slug_follows_github() {
    assert_eq!(
        slug(" `stack9` — energy conservation (paper §3.1, §4.1)"),
        "stack9--energy-conservation-paper-31-41"
    );
    assert_eq!(slug(" LIGGGHTS (Debian's 3.8.0)"), "liggghts-debians-380");
    assert_eq!(
        slug(" 5. What cannot be made identical"),
        "5-what-cannot-be-made-identical"
    );
}
