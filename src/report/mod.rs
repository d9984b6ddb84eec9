//! Reports of a verification run: HTML with SVG plots and Markdown for people, JSON and JUnit
//! XML for CI. (Being written; see issue 5.)

use crate::error::Result;
use crate::verify::VerifyReport;
use std::path::Path;

/// Writes `report.html`, `report.md`, `summary.json` and `junit.xml` into `out`.
pub fn write_all(_out: &Path, _report: &VerifyReport) -> Result<()> {
    Ok(())
}
