//! The Rust DEM engine: spheres and fixed planes, linear contacts in slots, velocity Verlet.
//!
//! One step, in [`World::step`]: half kick and drift → broad phase → narrow phase and history
//! merge → contact laws (parallel) → deterministic force scatter → half kick → energies.

pub mod broad;
pub mod energy;
pub mod hertz;
pub mod law;
pub mod specimen;
mod state;
mod world;

pub use energy::Energy;
pub use world::{ContactProbe, ContactState, Findings, Found, SphereState, StageTimers, World};
