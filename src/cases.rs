//! The canonical cases (docs/cases.md), shipped inside the binary from `cases/*.toml`, and the lookup
//! that turns a command-line name into a validated scene.

use crate::error::{Error, Result};
use crate::scene::{self, Setup};
use std::path::{Path, PathBuf};

pub struct Case {
    pub name: &'static str,
    pub file: &'static str,
    pub text: &'static str,
    /// Too long for a default `verify` or CI: run by `verify --full` (and the benchmarks).
    pub full: bool,
}

pub const CANONICAL: &[Case] = &[
    Case {
        name: "stack9",
        file: "cases/stack9.toml",
        text: include_str!("../cases/stack9.toml"),
        full: false,
    },
    Case {
        name: "drop-elastic",
        file: "cases/drop-elastic.toml",
        text: include_str!("../cases/drop-elastic.toml"),
        full: false,
    },
    Case {
        name: "drop-damped",
        file: "cases/drop-damped.toml",
        text: include_str!("../cases/drop-damped.toml"),
        full: false,
    },
    Case {
        name: "oblique-slide",
        file: "cases/oblique-slide.toml",
        text: include_str!("../cases/oblique-slide.toml"),
        full: false,
    },
    Case {
        name: "oblique-stick",
        file: "cases/oblique-stick.toml",
        text: include_str!("../cases/oblique-stick.toml"),
        full: false,
    },
    Case {
        name: "oblique-sweep",
        file: "cases/oblique-sweep.toml",
        text: include_str!("../cases/oblique-sweep.toml"),
        full: false,
    },
    Case {
        name: "rolling-plane",
        file: "cases/rolling-plane.toml",
        text: include_str!("../cases/rolling-plane.toml"),
        full: false,
    },
    Case {
        name: "rolling-pair",
        file: "cases/rolling-pair.toml",
        text: include_str!("../cases/rolling-pair.toml"),
        full: false,
    },
    Case {
        name: "biaxial-small",
        file: "cases/biaxial-small.toml",
        text: include_str!("../cases/biaxial-small.toml"),
        full: false,
    },
    Case {
        name: "biaxial-small-seed2",
        file: "cases/biaxial-small-seed2.toml",
        text: include_str!("../cases/biaxial-small-seed2.toml"),
        full: false,
    },
    Case {
        name: "biaxial-small-seed3",
        file: "cases/biaxial-small-seed3.toml",
        text: include_str!("../cases/biaxial-small-seed3.toml"),
        full: false,
    },
    Case {
        name: "biaxial-small-rolling",
        file: "cases/biaxial-small-rolling.toml",
        text: include_str!("../cases/biaxial-small-rolling.toml"),
        full: false,
    },
    Case {
        name: "biaxial-small-rolling-seed2",
        file: "cases/biaxial-small-rolling-seed2.toml",
        text: include_str!("../cases/biaxial-small-rolling-seed2.toml"),
        full: false,
    },
    Case {
        name: "biaxial-small-rolling-seed3",
        file: "cases/biaxial-small-rolling-seed3.toml",
        text: include_str!("../cases/biaxial-small-rolling-seed3.toml"),
        full: false,
    },
    Case {
        name: "biaxial-small-direct",
        file: "cases/biaxial-small-direct.toml",
        text: include_str!("../cases/biaxial-small-direct.toml"),
        full: false,
    },
    Case {
        name: "biaxial",
        file: "cases/biaxial.toml",
        text: include_str!("../cases/biaxial.toml"),
        full: true,
    },
    Case {
        name: "biaxial-seed2",
        file: "cases/biaxial-seed2.toml",
        text: include_str!("../cases/biaxial-seed2.toml"),
        full: true,
    },
    Case {
        name: "biaxial-seed3",
        file: "cases/biaxial-seed3.toml",
        text: include_str!("../cases/biaxial-seed3.toml"),
        full: true,
    },
    Case {
        name: "biaxial-direct",
        file: "cases/biaxial-direct.toml",
        text: include_str!("../cases/biaxial-direct.toml"),
        full: true,
    },
    Case {
        name: "chung-ooi-1-glass",
        file: "cases/chung-ooi-1-glass.toml",
        text: include_str!("../cases/chung-ooi-1-glass.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-1-limestone",
        file: "cases/chung-ooi-1-limestone.toml",
        text: include_str!("../cases/chung-ooi-1-limestone.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-2-al-alloy",
        file: "cases/chung-ooi-2-al-alloy.toml",
        text: include_str!("../cases/chung-ooi-2-al-alloy.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-2-mg-alloy",
        file: "cases/chung-ooi-2-mg-alloy.toml",
        text: include_str!("../cases/chung-ooi-2-mg-alloy.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-3-alumina-e02",
        file: "cases/chung-ooi-3-alumina-e02.toml",
        text: include_str!("../cases/chung-ooi-3-alumina-e02.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-3-alumina-e04",
        file: "cases/chung-ooi-3-alumina-e04.toml",
        text: include_str!("../cases/chung-ooi-3-alumina-e04.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-3-alumina-e06",
        file: "cases/chung-ooi-3-alumina-e06.toml",
        text: include_str!("../cases/chung-ooi-3-alumina-e06.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-3-alumina-e08",
        file: "cases/chung-ooi-3-alumina-e08.toml",
        text: include_str!("../cases/chung-ooi-3-alumina-e08.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-4-alumina",
        file: "cases/chung-ooi-4-alumina.toml",
        text: include_str!("../cases/chung-ooi-4-alumina.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-3-alumina-e02-yade",
        file: "cases/chung-ooi-3-alumina-e02-yade.toml",
        text: include_str!("../cases/chung-ooi-3-alumina-e02-yade.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-3-alumina-e04-yade",
        file: "cases/chung-ooi-3-alumina-e04-yade.toml",
        text: include_str!("../cases/chung-ooi-3-alumina-e04-yade.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-3-alumina-e06-yade",
        file: "cases/chung-ooi-3-alumina-e06-yade.toml",
        text: include_str!("../cases/chung-ooi-3-alumina-e06-yade.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-3-alumina-e08-yade",
        file: "cases/chung-ooi-3-alumina-e08-yade.toml",
        text: include_str!("../cases/chung-ooi-3-alumina-e08-yade.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-4-alumina-yade",
        file: "cases/chung-ooi-4-alumina-yade.toml",
        text: include_str!("../cases/chung-ooi-4-alumina-yade.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-5-steel",
        file: "cases/chung-ooi-5-steel.toml",
        text: include_str!("../cases/chung-ooi-5-steel.toml"),
        full: false,
    },
    Case {
        name: "chung-ooi-5-polyethylene",
        file: "cases/chung-ooi-5-polyethylene.toml",
        text: include_str!("../cases/chung-ooi-5-polyethylene.toml"),
        full: false,
    },
];

/// The cases a plain `verify` runs, or with `full` every one.
pub fn default_names(full: bool) -> Vec<String> {
    CANONICAL
        .iter()
        .filter(|c| full || !c.full)
        .map(|c| c.name.to_string())
        .collect()
}

/// Scenes for `crossdem bench` (and `cargo bench`), not verified: they measure speed where users
/// live, dense packings, and declare no tolerances.
pub const BENCHMARKS: &[Case] = &[
    Case {
        name: "lattice",
        file: "cases/lattice.toml",
        text: include_str!("../cases/lattice.toml"),
        full: true,
    },
    Case {
        name: "lattice-dense",
        file: "cases/lattice-dense.toml",
        text: include_str!("../cases/lattice-dense.toml"),
        full: true,
    },
];

/// A canonical case or a benchmark scene by name.
pub fn find(name: &str) -> Option<&'static Case> {
    CANONICAL.iter().chain(BENCHMARKS).find(|c| c.name == name)
}

/// Where a shipped case's side files (its packing) are found: the checkout's `cases/` when run
/// from one, else the crate's own, so that `crossdem run biaxial-small` works from any directory.
fn case_path(c: &Case) -> PathBuf {
    let here = Path::new(c.file);
    if here.exists() {
        here.to_path_buf()
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(c.file)
    }
}

/// A canonical case by name, or any path to a `.toml` scene.
pub fn load(name_or_path: &str) -> Result<Setup> {
    load_with(name_or_path, &crate::resources::Limits::default())
}

/// [`load`] with the limits a run is held to (`--max-memory`, `--max-disk`).
pub fn load_with(name_or_path: &str, limits: &crate::resources::Limits) -> Result<Setup> {
    let setup = if let Some(c) = find(name_or_path) {
        scene::parse_with(c.text, &case_path(c), limits)?
    } else {
        let path = PathBuf::from(name_or_path);
        if !(path.extension().is_some_and(|e| e == "toml") || path.exists()) {
            return Err(Error::UnknownCase {
                name: name_or_path.to_string(),
            });
        }
        scene::load_with(&path, limits)?
    };
    // Above the scene layer: which metrics the exact solution gives is the analytic module's.
    crate::analytic::refuse_uncovered(&setup)?;
    Ok(setup)
}
