//! Integration test: fragments torn from real reference pages, damaged and transformed by the
//! experiments, are located by the baseline and by the default method against known truth.

use folio_core::job::{CancelToken, Progress};
use folio_eval::bench::{run_bench, BenchConfig, Trial};
use folio_eval::damage::{DamageFamily, DamageLevel};
use folio_eval::documents::{discover_documents, select_documents};
use folio_eval::experiment::Experiment;
use folio_eval::metrics::Grade;
use folio_eval::tear::TearParams;
use folio_vision::cache::FeatureCache;
use std::path::Path;

fn share_good(trials: &[Trial], keep: impl Fn(&Trial) -> bool) -> f64 {
    let selected: Vec<&Trial> = trials.iter().filter(|t| keep(t)).collect();
    assert!(!selected.is_empty());
    selected.iter().filter(|t| t.grade == Grade::Good).count() as f64 / selected.len() as f64
}

#[test]
fn fragments_of_real_pages_are_located_against_known_truth() {
    let references = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/references");
    let documents = select_documents(
        discover_documents(&references).expect("discover"),
        &["letter-1882".into(), "house-plan".into()],
    )
    .expect("select");
    let config = BenchConfig {
        documents,
        methods: vec!["sift-bf".into(), "cascade".into()],
        family: DamageFamily::Classic,
        levels: vec![DamageLevel::None, DamageLevel::Medium],
        experiments: Experiment::all().to_vec(),
        fragments_per_document: 2,
        seed: 11,
        template_px: 1600,
        tear: TearParams::default(),
    };
    let run = run_bench(
        &config,
        &FeatureCache::disabled(),
        &Progress::silent(),
        &CancelToken::new(),
    )
    .expect("bench");
    assert_eq!(run.trials.len(), config.trial_count());
    assert!(run.trials.iter().all(|t| t.error.is_none()), "no trial errors");

    // Every rotation of an undamaged fragment is found, by both methods.
    for method in ["sift-bf", "cascade"] {
        let good = share_good(&run.trials, |t| {
            t.method == method && t.level == DamageLevel::None && t.experiment == Experiment::Rotation
        });
        assert!(good >= 0.95, "{method}: {good:.2} of undamaged rotations Good");
    }
    // Down to half size, medium damage included, the default method locates everything.
    let good_large = share_good(&run.trials, |t| {
        t.method == "cascade" && t.experiment == Experiment::Scale && t.value >= 0.5
    });
    assert!(good_large >= 0.95, "cascade: {good_large:.2} Good at scales >= 50 %");
    // A located fragment's footprint overlaps its true footprint.
    for trial in run.trials.iter().filter(|t| t.grade == Grade::Good) {
        assert!(trial.iou.unwrap_or(0.0) > 0.8, "Good trial with IoU {:?}", trial.iou);
    }
    // The default method fails less than the baseline over the whole run.
    let failed = |method: &str| {
        run.trials
            .iter()
            .filter(|t| t.method == method && t.grade == Grade::Failed)
            .count()
    };
    assert!(
        failed("cascade") <= failed("sift-bf"),
        "cascade {} vs sift-bf {} failures",
        failed("cascade"),
        failed("sift-bf")
    );
}

/// A run of one damage level damages each fragment exactly as a run of several levels does, so
/// that rerunning one cell of the benchmark reproduces it.
#[test]
fn a_level_gives_the_same_trials_whichever_other_levels_run() {
    let references = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/references");
    let documents = select_documents(
        discover_documents(&references).expect("discover"),
        &["letter-1882".into()],
    )
    .expect("select");
    let config = |levels: Vec<DamageLevel>| BenchConfig {
        documents: documents.clone(),
        methods: vec!["sift-bf".into()],
        family: DamageFamily::Classic,
        levels,
        experiments: vec![Experiment::Rotation],
        fragments_per_document: 1,
        seed: 5,
        template_px: 1000,
        tear: TearParams::default(),
    };
    let corner_errors = |levels: Vec<DamageLevel>| -> Vec<Option<f64>> {
        let run = run_bench(
            &config(levels),
            &FeatureCache::disabled(),
            &Progress::silent(),
            &CancelToken::new(),
        )
        .expect("bench");
        let mut strong: Vec<&Trial> = run.trials.iter().filter(|t| t.level == DamageLevel::Strong).collect();
        strong.sort_by(|a, b| a.value.total_cmp(&b.value));
        strong.iter().map(|t| t.corner_mae_px).collect()
    };
    let alone = corner_errors(vec![DamageLevel::Strong]);
    assert_eq!(alone.len(), 10);
    assert_eq!(alone, corner_errors(vec![DamageLevel::None, DamageLevel::Strong]));
}
