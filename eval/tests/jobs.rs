//! The benchmarks as library jobs: a locate benchmark's progress events arrive in order and
//! reach the total, and a cancelled one returns within half a second with the trials it ran.

use folio_core::job::{CancelToken, Progress, ProgressEvent};
use folio_eval::bench::{run_bench, BenchConfig};
use folio_eval::damage::{DamageFamily, DamageLevel};
use folio_eval::documents::{discover_documents, select_documents};
use folio_eval::experiment::Experiment;
use folio_eval::tear::TearParams;
use folio_vision::cache::FeatureCache;
use std::path::Path;
use std::time::{Duration, Instant};

fn config(levels: Vec<DamageLevel>) -> BenchConfig {
    let references = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/references");
    let documents = select_documents(
        discover_documents(&references).expect("references"),
        &["letter-1972".to_string()],
    )
    .expect("the typewritten letter");
    BenchConfig {
        documents,
        methods: vec!["sift-bf".into()],
        family: DamageFamily::Classic,
        levels,
        experiments: vec![Experiment::Rotation],
        fragments_per_document: 2,
        seed: 2026,
        template_px: 1200,
        tear: TearParams::default(),
    }
}

#[test]
fn progress_events_arrive_in_order_and_reach_the_total() {
    let config = config(vec![DamageLevel::None]);
    let (progress, events) = Progress::channel("bench");
    let run = run_bench(&config, &FeatureCache::disabled(), &progress, &CancelToken::new()).expect("bench");
    drop(progress);
    let events: Vec<ProgressEvent> = events.iter().collect();
    let total = config.trial_count() as u64;
    assert_eq!(run.trials.len() as u64, total);
    assert!(!run.cancelled);
    assert!(
        events.windows(2).all(|pair| pair[0].done < pair[1].done),
        "out of order"
    );
    assert!(events.iter().all(|e| e.total == total && e.job == "bench"));
    let last = events.last().expect("events");
    assert_eq!(last.done, total);
    assert_eq!(
        events.len() as u64,
        total + 1,
        "the total first, then one event per trial"
    );
}

#[test]
fn a_cancelled_locate_bench_returns_within_half_a_second_with_what_it_ran() {
    let config = config(DamageLevel::all().to_vec());
    let total = config.trial_count();
    let (progress, events) = Progress::channel("bench");
    let cancel = CancelToken::new();
    let worker = {
        let cancel = cancel.clone();
        std::thread::spawn(move || {
            let run = run_bench(&config, &FeatureCache::disabled(), &progress, &cancel);
            (run, Instant::now())
        })
    };
    // Cancel once a few trials have run.
    for event in events.iter() {
        if event.done >= 3 {
            break;
        }
    }
    let cancelled_at = Instant::now();
    cancel.cancel();
    let (run, returned_at) = worker.join().expect("the bench thread");
    let run = run.expect("a cancelled run is not an error");
    let latency = returned_at.duration_since(cancelled_at);
    assert!(
        latency < Duration::from_millis(500),
        "returned {latency:?} after the cancel"
    );
    assert!(run.cancelled);
    assert!(
        run.trials.len() >= 3 && run.trials.len() < total,
        "{} of {total} trials",
        run.trials.len()
    );
}
