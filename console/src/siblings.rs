//! The programs built beside `folio` that some benchmarks start (the simulated UR3, the
//! projector, the virtual workcell).

use anyhow::Context;
use std::path::PathBuf;

/// A binary built beside this one, or the command that builds it.
pub fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    let here = std::env::current_exe().context("cannot find the folio binary")?;
    let path = here.with_file_name(name);
    anyhow::ensure!(
        path.is_file(),
        "{} is missing; build it first: cargo build --release --workspace",
        path.display()
    );
    Ok(path)
}
