//! crossdem: a discrete element method core and a cross-validation harness.
//!
//! Data flows one way: [`scene`] (an engine-neutral TOML description) → an engine run
//! ([`dem`] for the Rust core, [`analytic`] for exact solutions) → a [`trace`] (a time series of
//! named quantities) → [`summary`] metrics → [`verify`] verdicts.

pub mod accumulate;
pub mod adapters;
pub mod analytic;
pub mod bench;
pub mod cases;
pub mod compare;
pub mod contact;
pub mod converge;
pub mod dem;
pub mod diff;
pub mod engine;
pub mod error;
pub mod guards;
pub mod integrity;
pub mod lifecycle;
pub mod pairs;
pub mod reference;
pub mod report;
pub mod resources;
pub mod run;
pub mod scene;
pub mod summary;
pub mod trace;
pub mod verify;
pub mod vtk;

pub use error::Error;
