//! LIGGGHTS adapter: scene → input deck → `liggghts -in … -screen none` → trace. (Issue 4.)

use super::{AdapterOptions, ExternalRun, Generated};
use crate::error::{Error, Result};
use crate::scene::Setup;

pub const ENGINE: &str = "liggghts";

pub fn generate(setup: &Setup) -> Result<Generated> {
    Err(Error::Unsupported {
        engine: ENGINE.into(),
        case: setup.name.clone(),
        why: "the LIGGGHTS adapter is not implemented yet".into(),
    })
}

pub fn run(setup: &Setup, _opts: &AdapterOptions) -> Result<ExternalRun> {
    generate(setup).map(|_| unreachable!())
}

/// Lines for `crossdem doctor`.
pub fn doctor() -> String {
    "liggghts           NOT CHECKED: the adapter is not implemented yet\n".into()
}
