//! What the `folio` binary's tests share: running it.

use std::process::{Command, Output};

/// Runs `folio` with `args`, logging only warnings, and returns what it did.
#[allow(dead_code)] // Each test binary uses one of the two.
pub fn folio(args: &[&str]) -> Output {
    folio_with_env(args, &[])
}

/// [`folio`] with extra environment variables.
#[allow(dead_code)]
pub fn folio_with_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_folio"))
        .args(args)
        .env("RUST_LOG", "warn")
        .envs(env.iter().copied())
        .output()
        .expect("run folio")
}

/// The console's end-to-end harness (only the console tests use it).
#[allow(dead_code)]
pub mod tmux_cell;
