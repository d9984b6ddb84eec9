//! The subcommands: their flags ([`args`]), then one file per group of commands, each command a
//! function from its parsed flags to an exit code. Text is made here and in `crossdem::report`,
//! at the edge; everything below works on types.

pub mod args;
pub mod bench;
pub mod compare;
pub mod scene;
pub mod verify;
