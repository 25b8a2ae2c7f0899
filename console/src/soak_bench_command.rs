//! `folio bench soak`: the arguments of the soak benchmark (`folio_eval::soak`: `folio-ursim`
//! and `folio-projector` under churning clients), its progress bar and its summary.

use crate::job_bar::run_with_bar;
use crate::siblings::sibling;
use clap::Args;
use folio_eval::soak::{self, SoakSettings};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `folio bench soak`.
#[derive(Args)]
pub struct SoakBenchArgs {
    /// Minutes the clients churn.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=600))]
    minutes: u64,
    /// Clients per process.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..=1000))]
    clients: u64,
    /// Seed of the clients' choices.
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// Report folder (`soak.json`, `soak.md`).
    #[arg(long, default_value = "bench-report")]
    out: PathBuf,
}

/// Runs `folio bench soak`; exits 1 when a process did not stay bounded.
pub fn run(args: SoakBenchArgs) -> anyhow::Result<ExitCode> {
    let settings = SoakSettings {
        duration_s: args.minutes * 60,
        clients: args.clients as usize,
        ursim: sibling("folio-ursim")?,
        projector: sibling("folio-projector")?,
        seed: args.seed,
    };
    let report = run_with_bar("bench soak", "seconds", |progress, cancel| {
        soak::run(&settings, progress, cancel)
    })?;
    report.write_report(&args.out)?;
    tracing::info!("soak report written to {}", args.out.display());
    println!("{}", serde_json::to_string(&report)?);
    Ok(if report.bounded() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
