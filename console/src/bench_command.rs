//! `folio bench`: the arguments of the damaged-fragment robustness benchmark
//! (`folio_eval::bench`) over the bundled references (or a subset), its progress bar, and its
//! summary as JSON; `folio bench robot` runs the robot's repeatability experiment instead
//! (`crate::robot_bench_command`), `folio bench segment` the segmentation benchmark
//! (`crate::segment_bench_command`), `folio bench soak` the servers' soak
//! (`crate::soak_bench_command`).

use crate::console_bench_command::{self, ConsoleBenchArgs};
use crate::job_bar::run_with_bar;
use crate::robot_bench_command::{self, RobotBenchArgs};
use crate::segment_bench_command::{self, SegmentBenchArgs};
use crate::soak_bench_command::{self, SoakBenchArgs};
use anyhow::Context;
use clap::{Args, Subcommand};
use folio_eval::bench::{run_bench, single_threaded_opencv, BenchConfig};
use folio_eval::damage::{DamageFamily, DamageLevel};
use folio_eval::documents::{discover_documents, select_documents};
use folio_eval::experiment::Experiment;
use folio_eval::tear::TearParams;
use folio_vision::cache::FeatureCache;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `folio bench`: the matcher benchmark's, unless another benchmark is named.
#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchArgs {
    /// Another benchmark than the matchers'.
    #[command(subcommand)]
    other: Option<OtherBench>,
    /// Folder of reference pages, `<type>/<name>.png|jpg`.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/references"))]
    references: PathBuf,
    /// Only these documents (names or types, comma separated).
    #[arg(long, value_delimiter = ',')]
    documents: Vec<String>,
    /// Methods to compare (comma separated); see `folio methods`.
    #[arg(long, value_delimiter = ',', default_value = "sift-bf,cascade-aliked")]
    methods: Vec<String>,
    /// The family of damage filters: classic (burn, stain, crumple; what the methods were
    /// developed on) or archival (water, ageing, fading, loss, tape, camera; held out).
    #[arg(long, default_value = "classic")]
    family: DamageFamily,
    /// Damage levels (comma separated): none, medium, strong, very-strong.
    #[arg(long, value_delimiter = ',', default_value = "none,medium,strong,very-strong")]
    levels: Vec<DamageLevel>,
    /// Experiments (comma separated): rotation, scale.
    #[arg(long, value_delimiter = ',', default_value = "rotation,scale")]
    experiments: Vec<Experiment>,
    /// Fragments torn from each document.
    #[arg(long, default_value_t = 3)]
    fragments: usize,
    /// Seed of the fragment generator and the damage filters.
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// Longer side of each template in pixels.
    #[arg(long, default_value_t = 1600)]
    template_px: i32,
    /// Worker threads (documents run in parallel); default: all cores.
    #[arg(long)]
    threads: Option<usize>,
    /// Do not read or write the template feature cache.
    #[arg(long)]
    no_cache: bool,
    /// Report folder.
    #[arg(long, default_value = "bench-report")]
    out: PathBuf,
}

/// The benchmarks `folio bench` runs besides the matchers'.
#[derive(Subcommand)]
enum OtherBench {
    /// The robot's placement repeatability on the simulated cell (4, 16 and 64 cm² fragments,
    /// noise model on and off), written to robot.json, robot.md and robot-boxplot.svg.
    Robot(RobotBenchArgs),
    /// Segmentation of synthetic table scenes by every method, scored against the truth,
    /// written to segmentation.json and segmentation.md.
    Segment(SegmentBenchArgs),
    /// folio-ursim and folio-projector under churning clients (200 each, 10 minutes):
    /// threads, descriptors and memory, written to soak.json and soak.md.
    Soak(SoakBenchArgs),
    /// The operator console's key-to-redraw time while its jobs run.
    Console(ConsoleBenchArgs),
}

/// Runs `folio bench` (or the benchmark it names).
pub fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    match args.other {
        Some(OtherBench::Robot(robot)) => robot_bench_command::run(robot),
        Some(OtherBench::Segment(segment)) => segment_bench_command::run(segment),
        Some(OtherBench::Soak(soak)) => soak_bench_command::run(soak),
        Some(OtherBench::Console(console)) => console_bench_command::run(console),
        None => run_matchers(args),
    }
}

/// Runs the matcher benchmark.
fn run_matchers(args: BenchArgs) -> anyhow::Result<ExitCode> {
    let documents = select_documents(discover_documents(&args.references)?, &args.documents)?;
    let config = BenchConfig {
        documents,
        methods: args.methods,
        family: args.family,
        levels: args.levels,
        experiments: args.experiments,
        fragments_per_document: args.fragments,
        seed: args.seed,
        template_px: args.template_px,
        tear: TearParams::default(),
    };
    if let Some(threads) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
            .context("setting up worker threads")?;
    }
    single_threaded_opencv()?;
    let cache = if args.no_cache {
        FeatureCache::disabled()
    } else {
        FeatureCache::in_user_cache_dir()
    };
    tracing::info!(
        "{} documents x {} fragments x {} levels x {} experiments x {} methods = {} trials",
        config.documents.len(),
        config.fragments_per_document,
        config.levels.len(),
        config.experiments.len(),
        config.methods.len(),
        config.trial_count()
    );
    let run = run_with_bar("bench", "trials", |progress, cancel| {
        run_bench(&config, &cache, progress, cancel)
    })?;
    let summary = run.write_report(&config, &args.out)?;
    tracing::info!("report written to {}", args.out.display());
    println!("{}", serde_json::to_string(&summary)?);
    Ok(ExitCode::SUCCESS)
}
