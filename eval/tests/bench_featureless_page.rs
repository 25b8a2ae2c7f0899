//! A page that gives a method no features fails that method's trials and the benchmark goes
//! on: the held-out `storm-road` (a motion-blurred storm photograph) has no SIFT keypoints at
//! 1600 px, and it runs beside a page that has.

use folio_core::job::{CancelToken, Progress};
use folio_eval::bench::{run_bench, BenchConfig};
use folio_eval::damage::{DamageFamily, DamageLevel};
use folio_eval::documents::{discover_documents, select_documents};
use folio_eval::experiment::Experiment;
use folio_eval::metrics::Grade;
use folio_eval::tear::TearParams;
use folio_vision::cache::FeatureCache;
use std::path::Path;

fn document(set: &str, name: &str) -> Vec<folio_eval::documents::Document> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data").join(set);
    select_documents(discover_documents(&root).expect(set), &[name.to_string()]).expect(name)
}

#[test]
fn a_featureless_page_fails_its_trials_and_the_run_goes_on() {
    let mut documents = document("held-out", "storm-road");
    documents.extend(document("references", "letter-1972"));
    let config = BenchConfig {
        documents,
        methods: vec!["sift-bf".into()],
        family: DamageFamily::Classic,
        levels: vec![DamageLevel::None],
        experiments: vec![Experiment::Rotation],
        fragments_per_document: 1,
        seed: 2026,
        template_px: 1600,
        tear: TearParams::default(),
    };
    let (progress, _events) = Progress::channel("bench");
    let run = run_bench(&config, &FeatureCache::disabled(), &progress, &CancelToken::new()).expect("bench");
    assert_eq!(run.trials.len(), config.trial_count());
    let (storm, letter): (Vec<_>, Vec<_>) = run.trials.iter().partition(|t| t.document == "storm-road");
    assert_eq!(storm.len(), letter.len());
    for trial in &storm {
        assert_eq!(trial.grade, Grade::Failed);
        let error = trial.error.as_deref().unwrap_or_default();
        assert!(error.contains("no usable features"), "{error}");
    }
    assert!(letter.iter().all(|t| t.error.is_none()));
    assert!(letter.iter().filter(|t| t.grade == Grade::Good).count() >= letter.len() / 2);
}
