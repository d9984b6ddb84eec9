//! Exact solutions: the drop on a linear spring–dashpot wall, and the stack's initial energy.
pub mod drop;
