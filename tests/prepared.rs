//! The committed packings are what their preparation scenes make, as `cases/packings/README.md`
//! records it: a packing whose preparation scene changed since it was written is stale, like a
//! stored reference whose script hash moved, and is reported here rather than sheared from.
//!
//! Re-running a preparation takes minutes (the full specimen's, about ten on two cores), so this
//! test checks the record, not the dynamics: every packing a case starts from is committed and
//! listed, its bytes are the listed sha256, and its preparation scene is the listed sha256. That
//! the dynamics reproduce the bytes was checked when each row was written (the README says how).

use std::collections::BTreeMap;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn sha256_of(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    crossdem::adapters::process::sha256_hex(&bytes)
}

/// The provenance table's rows: packing file → (preparation scene, its sha256, packing sha256).
fn provenance() -> BTreeMap<String, (String, String, String)> {
    let text = std::fs::read_to_string(root().join("cases/packings/README.md")).unwrap();
    let mut rows = BTreeMap::new();
    for line in text.lines() {
        let cells: Vec<&str> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(str::trim)
            .collect();
        let unquote = |s: &str| s.trim_matches('`').to_string();
        if cells.len() >= 4 && cells[0].starts_with('`') && cells[0].ends_with(".csv`") {
            let file = unquote(cells[0]);
            let row = (
                unquote(cells[1]),
                cells[2].to_string(),
                cells[3].to_string(),
            );
            assert!(
                rows.insert(file.clone(), row).is_none(),
                "{file} is listed twice in cases/packings/README.md"
            );
        }
    }
    rows
}

#[test]
fn every_committed_packing_is_the_one_its_preparation_scene_records() {
    let rows = provenance();
    let mut packings: Vec<String> = std::fs::read_dir(root().join("cases/packings"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".csv"))
        .collect();
    packings.sort();
    assert!(!packings.is_empty(), "cases/packings/ holds no packing");
    for name in &packings {
        let Some((prep, prep_sha, packing_sha)) = rows.get(name) else {
            panic!("cases/packings/{name} has no provenance row in cases/packings/README.md");
        };
        let now = sha256_of(&root().join("cases/packings").join(name));
        assert_eq!(
            &now, packing_sha,
            "cases/packings/{name} is not the file its provenance row records"
        );
        let scene = root().join(prep);
        assert!(
            scene.exists(),
            "{name}: its preparation scene {prep} is missing"
        );
        assert_eq!(
            &sha256_of(&scene),
            prep_sha,
            "{name} is stale: {prep} changed since the packing was written; run \
             `crossdem run {prep} --write-packing cases/packings/{name}` and update its row"
        );
    }
    for file in rows.keys() {
        assert!(
            packings.contains(file),
            "cases/packings/README.md lists {file}, which is not committed"
        );
    }
}

#[test]
fn every_case_that_starts_from_a_packing_finds_it_committed() {
    let rows = provenance();
    let mut starting = 0;
    for entry in std::fs::read_dir(root().join("cases")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let scene = crossdem::scene::parse_file(&std::fs::read_to_string(&path).unwrap(), &path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let Some(p) = scene.packing else { continue };
        starting += 1;
        let file = p.file.strip_prefix("packings/").unwrap_or_else(|| {
            panic!(
                "{}: a canonical case's packing lives in cases/packings/",
                path.display()
            )
        });
        assert!(
            rows.contains_key(file),
            "{} starts from {}, which cases/packings/README.md does not list",
            path.display(),
            p.file
        );
    }
    assert!(
        starting >= 6,
        "the biaxial cases start from packings; found {starting}"
    );
}
