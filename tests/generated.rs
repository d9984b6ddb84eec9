//! The committed `yade_scripts/` and `liggghts_inputs/` must equal what the generators write
//! (rust-analyzer's `ensure_file_contents`). On a difference the test prints a diff and fails;
//! `cargo run --release -- regenerate` (or this test with CROSSDEM_BLESS=1) rewrites them.

use crossdem::adapters::{committed_dir, generate, COMMITTED_ENGINES};
use crossdem::cases;
use crossdem::Error;
use std::path::Path;

/// A small line diff: the first differing lines with context.
fn diff(old: &str, new: &str) -> String {
    let (a, b): (Vec<&str>, Vec<&str>) = (old.lines().collect(), new.lines().collect());
    let mut out = String::new();
    let mut shown = 0;
    for i in 0..a.len().max(b.len()) {
        let (x, y) = (a.get(i), b.get(i));
        if x != y {
            out.push_str(&format!(
                "line {}:\n  committed: {}\n  generated: {}\n",
                i + 1,
                x.unwrap_or(&"<none>"),
                y.unwrap_or(&"<none>")
            ));
            shown += 1;
            if shown == 10 {
                out.push_str("  …\n");
                break;
            }
        }
    }
    out
}

#[test]
fn committed_scripts_and_decks_equal_the_generators_output() {
    let bless = std::env::var_os("CROSSDEM_BLESS").is_some();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut problems = Vec::new();
    for c in cases::CANONICAL {
        let setup = cases::load(c.name).unwrap();
        for engine in COMMITTED_ENGINES {
            let dir = committed_dir(root, engine, c.name);
            match generate(&setup, engine) {
                Ok(g) => {
                    for (name, text) in &g.files {
                        let path = dir.join(name);
                        let old = std::fs::read_to_string(&path).unwrap_or_default();
                        if &old != text {
                            if bless {
                                g.write_to(&dir).unwrap();
                            } else {
                                problems.push(format!(
                                    "{} differs from the generator:\n{}",
                                    path.display(),
                                    diff(&old, text)
                                ));
                            }
                        }
                    }
                }
                Err(Error::Unsupported { why, .. }) => {
                    if dir.exists() {
                        problems.push(format!(
                            "{} is committed but the generator refuses the case: {why}",
                            dir.display()
                        ));
                    }
                }
                Err(e) => problems.push(format!("{} {}: {e}", c.name, engine.name())),
            }
        }
    }
    assert!(
        problems.is_empty(),
        "{}\nregenerate with `cargo run --release -- regenerate`",
        problems.join("\n")
    );
}
