//! `folio demo`: a whole reconstruction on the virtual workcell (`folio_workcell::demo`), with
//! its pictures, placements and calibration written to `--out` and the contract's JSON line
//! last on stdout.

use crate::job_bar::run_with_bar;
use anyhow::Context;
use clap::{Args, ValueEnum};
use folio_eval::damage::DamageLevel;
use folio_vision::DEFAULT_METHOD;
use folio_workcell::demo::{run_demo, DemoSettings, Mode};
use std::path::PathBuf;
use std::process::ExitCode;

/// Who places the fragments.
#[derive(Clone, Copy, ValueEnum)]
enum ModeArg {
    /// The robot, correcting once what the camera finds out of tolerance.
    Automatic,
    /// A simulated person at the projected target (about 1.5 mm and 1.5 degrees off).
    Manual,
}

#[derive(Args)]
pub struct DemoArgs {
    /// The reference page (the template).
    #[arg(long, default_value = "data/references/handwritten/letter-1882.jpg")]
    template: PathBuf,
    /// Pieces the page is torn into (1 to 60; 10 fit the detection area comfortably).
    #[arg(long, default_value_t = 10)]
    fragments: usize,
    /// Seed of the tear, damage, scatter and the person's error.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Damage of the pieces: none, medium, strong, very-strong.
    #[arg(long, default_value = "medium")]
    damage: DamageLevel,
    /// Who places the fragments.
    #[arg(long, value_enum, default_value = "automatic")]
    mode: ModeArg,
    /// The localisation method.
    #[arg(long, default_value = DEFAULT_METHOD)]
    method: String,
    /// Simulated robot seconds per wall-clock second (1 to 100).
    #[arg(long, default_value_t = 10.0)]
    time_scale: f64,
    /// Where the pictures, placements and calibration go.
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
}

pub fn run(args: DemoArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        (1.0..=100.0).contains(&args.time_scale),
        "--time-scale must be 1 to 100, not {}",
        args.time_scale
    );
    let settings = DemoSettings {
        template: args.template.clone(),
        fragments: args.fragments,
        seed: args.seed,
        damage: args.damage,
        mode: match args.mode {
            ModeArg::Automatic => Mode::Automatic,
            ModeArg::Manual => Mode::Manual,
        },
        method: args.method,
        time_scale: args.time_scale,
        threads: 2,
    };
    let outcome = run_with_bar("demo", "fragments", |progress, cancel| {
        run_demo(&settings, &args.out, progress, cancel)
    })
    .with_context(|| format!("the demo on {}", args.template.display()))?;
    tracing::info!(
        "{} of {} placed correctly; pictures, placements and calibration in {}",
        outcome.placed_correctly,
        outcome.fragments,
        args.out.display()
    );
    println!(
        "{}",
        serde_json::json!({
            "fragments": outcome.fragments,
            "located": outcome.located,
            "placed_correctly": outcome.placed_correctly,
            "seconds": (outcome.seconds * 10.0).round() / 10.0,
        })
    );
    Ok(ExitCode::SUCCESS)
}
