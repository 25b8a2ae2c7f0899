//! One module per subcommand: its arguments and what it does with them.

pub mod bench;
pub mod board;
pub mod handeye;
pub mod homography;
pub mod intrinsics;
pub mod pattern;
pub mod plane;
pub mod samples;

use anyhow::Context;
use folio_core::CalibrationFile;
use std::path::Path;

/// Reads the cell's calibration file (or starts one), lets `update` set one part, and writes it
/// back atomically; the other parts are kept as they were.
pub fn update_calibration_file(path: &Path, update: impl FnOnce(&mut CalibrationFile)) -> anyhow::Result<()> {
    let mut file = CalibrationFile::load_or_new(path)?;
    update(&mut file);
    file.save(path)?;
    tracing::info!("updated {}", path.display());
    Ok(())
}

/// Reads a JSON input file, naming it in every error.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid input", path.display()))
}

/// Writes a JSON result file, naming it in the error.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("cannot write {}", path.display()))
}
