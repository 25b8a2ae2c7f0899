//! What the `folio` binary's tests share: running it.

use std::process::{Command, Output};

/// Runs `folio` with `args`, logging only warnings, and returns what it did.
pub fn folio(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_folio"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run folio")
}
