//! Exact solutions: the drop on a linear spring–dashpot wall, the Hertz normal impact, and the
//! stack's initial energy.
pub mod drop;
pub mod hertz;
