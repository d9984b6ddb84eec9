//! Which engine produced a result, as a type: a tolerance's two sides, a check's pair and the
//! engines of a verification run name engines with it, so that no code compares names as text.
//! It depends on nothing in the crate, so every module may use it.

use std::fmt;
use std::str::FromStr;

/// An engine outside this crate, run through its generated input. A command-line value too:
/// the flags that only an external engine can satisfy (`--as`, `generate --engine`,
/// `refresh-references --engines`) take this type, so their help lists these two alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, clap::ValueEnum)]
pub enum External {
    /// YADE, through the generated Python script.
    Yade,
    /// LIGGGHTS, through the generated input deck.
    Liggghts,
}

impl External {
    pub const ALL: [External; 2] = [External::Yade, External::Liggghts];

    pub fn name(self) -> &'static str {
        match self {
            External::Yade => "yade",
            External::Liggghts => "liggghts",
        }
    }
}

/// One side of a comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum EngineId {
    /// The Rust core, under the scene's own conventions.
    Crossdem,
    /// The core under an external engine's conventions (`crossdem@yade`): it runs live like
    /// the core, and isolates what the conventions explain from what they do not.
    CrossdemAs(External),
    /// The exact solution, where the scene has one.
    Analytic,
    External(External),
}

impl EngineId {
    /// Every id a scene may name, in the order messages list them.
    pub const ALL: [EngineId; 6] = [
        EngineId::Analytic,
        EngineId::Crossdem,
        EngineId::CrossdemAs(External::Yade),
        EngineId::CrossdemAs(External::Liggghts),
        EngineId::External(External::Yade),
        EngineId::External(External::Liggghts),
    ];

    /// Whether the core produces it (and so it always runs live).
    pub fn is_core(self) -> bool {
        matches!(self, EngineId::Crossdem | EngineId::CrossdemAs(_))
    }

    /// The names of `ids`, comma-separated, for messages.
    pub fn listed(ids: &[EngineId]) -> String {
        ids.iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl fmt::Display for External {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for EngineId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EngineId::Crossdem => f.write_str("crossdem"),
            EngineId::CrossdemAs(e) => write!(f, "crossdem@{e}"),
            EngineId::Analytic => f.write_str("analytic"),
            EngineId::External(e) => f.write_str(e.name()),
        }
    }
}

/// The unknown name, for the caller's message (which knows which ids the field accepts).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownEngine(pub String);

impl FromStr for External {
    type Err = UnknownEngine;
    fn from_str(s: &str) -> Result<External, UnknownEngine> {
        External::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| UnknownEngine(s.to_string()))
    }
}

impl FromStr for EngineId {
    type Err = UnknownEngine;
    fn from_str(s: &str) -> Result<EngineId, UnknownEngine> {
        EngineId::ALL
            .into_iter()
            .find(|e| e.to_string() == s)
            .ok_or_else(|| UnknownEngine(s.to_string()))
    }
}

/// The engines this build can run: what `run --engine` and the adapters' generators take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Engine {
    /// The Rust core.
    Crossdem,
    /// The exact solution (drop cases).
    Analytic,
    /// YADE, through the generated Python script.
    Yade,
    /// LIGGGHTS, through the generated input deck.
    Liggghts,
}

impl Engine {
    pub fn name(self) -> &'static str {
        match self {
            Engine::Crossdem => "crossdem",
            Engine::Analytic => "analytic",
            Engine::Yade => "yade",
            Engine::Liggghts => "liggghts",
        }
    }
}

impl From<External> for Engine {
    fn from(e: External) -> Engine {
        match e {
            External::Yade => Engine::Yade,
            External::Liggghts => Engine::Liggghts,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_read_back() {
        for e in EngineId::ALL {
            assert_eq!(e.to_string().parse::<EngineId>(), Ok(e));
        }
        assert!("crossdem@analytic".parse::<EngineId>().is_err());
        assert!("Yade".parse::<EngineId>().is_err());
    }
}
