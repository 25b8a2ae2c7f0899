//! `xfeat-mnn` with the real XFeat weights (exported to ONNX by the set-up) on fragments torn
//! from two real pages and turned through the rotation experiment: at the turns it searches
//! (0 and 180 degrees among the experiment's) every fragment is located Good, and most of the
//! other angles too, within XFeat's tolerance of about 20 degrees.

use folio_eval::bench::{run_bench, BenchConfig, Trial};
use folio_eval::damage::DamageLevel;
use folio_eval::documents::{discover_documents, select_documents};
use folio_eval::experiment::Experiment;
use folio_eval::metrics::Grade;
use folio_eval::tear::TearParams;
use folio_vision::cache::FeatureCache;
use std::path::Path;

#[test]
fn xfeat_locates_turned_fragments_of_a_photograph_and_a_form() {
    let references = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/references");
    let documents = select_documents(
        discover_documents(&references).expect("discover"),
        &["aitzgorri".into(), "form".into()],
    )
    .expect("select");
    let config = BenchConfig {
        documents,
        methods: vec!["xfeat-mnn".into()],
        levels: vec![DamageLevel::None],
        experiments: vec![Experiment::Rotation],
        fragments_per_document: 2,
        seed: 2026,
        template_px: 1600,
        tear: TearParams::default(),
    };
    let run = run_bench(&config, &FeatureCache::disabled(), &|_| {}).expect("bench (is the XFeat model installed?)");
    assert!(run.trials.iter().all(|t| t.error.is_none()), "no trial errors");
    let good = |keep: &dyn Fn(&Trial) -> bool| {
        let kept: Vec<&Trial> = run.trials.iter().filter(|t| keep(t)).collect();
        kept.iter().filter(|t| t.grade == Grade::Good).count() as f64 / kept.len() as f64
    };
    let searched = good(&|t| t.value == 0.0 || t.value == 180.0);
    assert_eq!(searched, 1.0, "every fragment at 0 and 180 degrees is Good");
    let all = good(&|_| true);
    assert!(all >= 0.6, "{all:.2} of all turns Good");
}
