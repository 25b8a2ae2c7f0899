//! Ablation of the default method (`cascade`): each idea switched off in turn, on the same
//! fragments, to show what it buys. Prints a Markdown table.
//!
//!     cargo run --release -p folio-eval --example ablation -- [LEVELS] [EXPERIMENT]
//!
//! LEVELS defaults to `strong,very-strong`, EXPERIMENT to `scale` (where the ideas differ most);
//! all 13 reference documents, 3 fragments each, seed 2026.

use folio_core::job::{CancelToken, Progress};
use folio_eval::bench::{run_bench_with, single_threaded_opencv, BenchConfig};
use folio_eval::damage::{DamageFamily, DamageLevel};
use folio_eval::documents::discover_documents;
use folio_eval::experiment::Experiment;
use folio_eval::metrics::Grade;
use folio_eval::tear::TearParams;
use folio_vision::cache::FeatureCache;
use folio_vision::methods::robust_sift::RobustSift;
use folio_vision::Matcher;
use std::path::Path;

/// (name, change to the default method).
type Variant = (&'static str, fn(&mut RobustSift));

const VARIANTS: [Variant; 8] = [
    ("cascade (all ideas)", |_| {}),
    ("plain SIFT descriptors instead of RootSIFT", |m| {
        m.template.sift.root_sift = false;
        m.stages.iter_mut().for_each(|s| s.sift.root_sift = false);
    }),
    ("template features at full size only", |m| m.template.levels = vec![1.0]),
    ("no enlargement of small fragments", |m| {
        m.stages.iter_mut().for_each(|s| s.upsample_below_px = 0.0)
    }),
    ("no k-nearest-neighbour round", |m| {
        m.stages.iter_mut().for_each(|s| s.candidates_per_feature = 0)
    }),
    ("one hypothesis per round", |m| {
        m.stages.iter_mut().for_each(|s| s.hypotheses = 1)
    }),
    ("no dense search for tiny fragments", |m| m.dense = None),
    ("no verification (first RANSAC pose wins)", |m| {
        m.accept_score = -1.0;
        m.min_score = -1.0;
    }),
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let levels: Vec<DamageLevel> = args
        .first()
        .map(String::as_str)
        .unwrap_or("strong,very-strong")
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let experiment: Experiment = args.get(1).map(String::as_str).unwrap_or("scale").parse()?;
    let references = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/references");
    let config = BenchConfig {
        documents: discover_documents(&references)?,
        methods: Vec::new(),
        family: DamageFamily::Classic,
        levels: levels.clone(),
        experiments: vec![experiment],
        fragments_per_document: 3,
        seed: 2026,
        template_px: 1600,
        tear: TearParams::default(),
    };
    single_threaded_opencv()?;
    let cache = FeatureCache::in_user_cache_dir();
    let level_names: Vec<&str> = levels.iter().map(|l| l.name()).collect();
    println!(
        "| variant | {} | all | wrong poses | mean ms |",
        level_names.join(" | ")
    );
    println!("|---|{}---|---|---|", "---|".repeat(levels.len()));
    for (name, change) in VARIANTS {
        let mut method = RobustSift::cascade();
        change(&mut method);
        let matchers: Vec<Box<dyn Matcher>> = vec![Box::new(method)];
        let run = run_bench_with(&config, &matchers, &cache, &Progress::silent(), &CancelToken::new())?;
        let failed = |keep: &dyn Fn(&folio_eval::bench::Trial) -> bool| {
            let selected: Vec<_> = run.trials.iter().filter(|t| keep(t)).collect();
            100.0 * selected.iter().filter(|t| t.grade == Grade::Failed).count() as f64 / selected.len().max(1) as f64
        };
        let per_level: Vec<String> = levels
            .iter()
            .map(|&l| format!("{:.1}", failed(&|t| t.level == l)))
            .collect();
        let wrong = 100.0
            * run
                .trials
                .iter()
                .filter(|t| t.found && t.grade == Grade::Failed)
                .count() as f64
            / run.trials.len() as f64;
        let mean_ms = run.trials.iter().map(|t| t.ms).sum::<f64>() / run.trials.len() as f64;
        println!(
            "| {name} | {} | {:.1} | {wrong:.1} | {mean_ms:.0} |",
            per_level.join(" | "),
            failed(&|_| true)
        );
    }
    Ok(())
}
