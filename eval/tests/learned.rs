//! The learned methods with the real XFeat, LighterGlue, DISK and DISK-LightGlue weights
//! (exported to ONNX by the set-up), on real pages:
//! - `xfeat-mnn` on fragments turned through the rotation experiment: at the turns it searches
//!   (0 and 180 degrees among the experiment's) every fragment is located Good, and most of the
//!   other angles too, within XFeat's tolerance of about 20 degrees;
//! - LighterGlue on XFeat's keypoints, and LightGlue on DISK's, match a crop of a page to a
//!   larger crop around it at the true offset;
//! - `xfeat-lighterglue` locates more strongly damaged, shrunken fragments than `xfeat-mnn`,
//!   and `cascade-disk` more very strongly damaged, shrunken ones than `cascade`;
//! - the SuperPoint runner decodes a graph of the published architecture (random weights, as
//!   no registry has the real ones): coordinates, border, mask, descriptors, wrong graphs.

use folio_eval::bench::{run_bench, BenchConfig, Trial};
use folio_eval::damage::DamageLevel;
use folio_eval::documents::{discover_documents, select_documents};
use folio_eval::experiment::Experiment;
use folio_eval::metrics::Grade;
use folio_eval::tear::TearParams;
use folio_vision::cache::FeatureCache;
use folio_vision::learned::disk::{self, Disk};
use folio_vision::learned::keypoints::Keypoints;
use folio_vision::learned::lightglue::{KeypointSet, LightGlue};
use folio_vision::learned::superpoint::{self, SuperPoint};
use folio_vision::learned::xfeat::{self, XFeat};
use folio_vision::methods::learned::{DISK_LIGHTGLUE_FILE, LIGHTERGLUE_FILE};
use folio_vision::onnx::ModelStore;
use opencv::core::{self, Mat, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use std::path::{Path, PathBuf};

fn references() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/references")
}

fn two_documents_config(methods: &[&str], level: DamageLevel, experiment: Experiment) -> BenchConfig {
    config(&["aitzgorri", "form"], 2, methods, level, experiment)
}

fn config(
    documents: &[&str],
    fragments_per_document: usize,
    methods: &[&str],
    level: DamageLevel,
    experiment: Experiment,
) -> BenchConfig {
    let names: Vec<String> = documents.iter().map(|d| d.to_string()).collect();
    let documents = select_documents(discover_documents(&references()).expect("discover"), &names).expect("select");
    BenchConfig {
        documents,
        methods: methods.iter().map(|m| m.to_string()).collect(),
        levels: vec![level],
        experiments: vec![experiment],
        fragments_per_document,
        seed: 2026,
        template_px: 1600,
        tear: TearParams::default(),
    }
}

fn good_count(trials: &[Trial], method: &str) -> usize {
    trials
        .iter()
        .filter(|t| t.method == method && t.grade == Grade::Good)
        .count()
}

#[test]
fn xfeat_locates_turned_fragments_of_a_photograph_and_a_form() {
    let config = two_documents_config(&["xfeat-mnn"], DamageLevel::None, Experiment::Rotation);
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

/// Detects keypoints (with `detect`) in a crop of a real page and in a larger crop around it,
/// matches them with `matcher`, and checks that at least `min_matches` are found and at least
/// `min_share` of them lie within 3 px of the true offset.
fn assert_matches_at_the_true_offset(
    mut detect: impl FnMut(&Mat) -> Keypoints,
    matcher: &mut LightGlue,
    min_matches: usize,
    min_share: f64,
) {
    let page = folio_vision::images::read_bgr(&references().join("landscape/aitzgorri.jpg")).expect("page");
    let mut gray = Mat::default();
    imgproc::cvt_color_def(&page, &mut gray, imgproc::COLOR_BGR2GRAY).expect("gray");
    let view = Rect::new(1200, 800, 640, 480);
    // Not multiples of 8 or 16, so the networks' cells fall differently on the two crops.
    let (dx, dy) = (150, 110);
    let crop = Rect::new(view.x + dx, view.y + dy, 320, 240);
    let mut keypoints_of = |rect: Rect| detect(&Mat::roi(&gray, rect).expect("roi").try_clone().expect("copy"));
    let (small, large) = (keypoints_of(crop), keypoints_of(view));
    let pairs = matcher
        .match_sets(
            &KeypointSet {
                points: &small.points,
                descriptors: &small.descriptors,
                image_size: (crop.width, crop.height),
            },
            &KeypointSet {
                points: &large.points,
                descriptors: &large.descriptors,
                image_size: (view.width, view.height),
            },
            0.1,
        )
        .expect("match");
    let on_offset = pairs
        .iter()
        .filter(|p| {
            let (a, b) = (small.points[p.a], large.points[p.b]);
            ((b.x - a.x - dx as f32).powi(2) + (b.y - a.y - dy as f32).powi(2)).sqrt() <= 3.0
        })
        .count();
    assert!(pairs.len() >= min_matches, "{} matches", pairs.len());
    assert!(
        on_offset as f64 >= min_share * pairs.len() as f64,
        "{on_offset} of {} matches at the true offset",
        pairs.len()
    );
    assert!(pairs.iter().all(|p| p.score > 0.1 && p.score <= 1.0));
}

#[test]
fn lighterglue_matches_xfeat_keypoints_of_a_crop_to_the_page_around_it() {
    let store = ModelStore::in_user_cache_dir();
    let mut network = XFeat::load(&store, 2).expect("XFeat model (run scripts/models/fetch.py)");
    let mut matcher = LightGlue::load(&store, LIGHTERGLUE_FILE, xfeat::DESCRIPTOR_DIM, 2)
        .expect("LighterGlue model (run scripts/models/fetch.py)");
    // Measured: 102 of 150 LighterGlue matches within 2 px, 123 within 4 px (DISK: 115 of 115).
    assert_matches_at_the_true_offset(
        |image| network.detect(image, None, 512).expect("detect"),
        &mut matcher,
        100,
        0.7,
    );
}

#[test]
fn lightglue_matches_disk_keypoints_of_a_crop_to_the_page_around_it() {
    let store = ModelStore::in_user_cache_dir();
    let mut network = Disk::load(&store, 2).expect("DISK model (run scripts/models/fetch.py)");
    let mut matcher = LightGlue::load(&store, DISK_LIGHTGLUE_FILE, disk::DESCRIPTOR_DIM, 2)
        .expect("DISK LightGlue model (run scripts/models/fetch.py)");
    assert_matches_at_the_true_offset(
        |image| network.detect(image, None, 512).expect("detect"),
        &mut matcher,
        100,
        0.95,
    );
}

#[test]
fn lighterglue_locates_more_strongly_damaged_shrunken_fragments_than_mutual_nearest_neighbour() {
    let config = two_documents_config(
        &["xfeat-mnn", "xfeat-lighterglue"],
        DamageLevel::Strong,
        Experiment::Scale,
    );
    let run = run_bench(&config, &FeatureCache::disabled(), &|_| {}).expect("bench (are the XFeat models installed?)");
    assert!(run.trials.iter().all(|t| t.error.is_none()), "no trial errors");
    let (mnn, lighterglue) = (
        good_count(&run.trials, "xfeat-mnn"),
        good_count(&run.trials, "xfeat-lighterglue"),
    );
    assert!(
        lighterglue > mnn,
        "xfeat-lighterglue {lighterglue} Good, xfeat-mnn {mnn}"
    );
}

#[test]
fn disk_lightglue_places_shrunken_very_strongly_damaged_fragments_that_cascade_cannot() {
    let config = config(
        &["letter-1882"],
        1,
        &["cascade", "cascade-disk"],
        DamageLevel::VeryStrong,
        Experiment::Scale,
    );
    let run = run_bench(&config, &FeatureCache::disabled(), &|_| {}).expect("bench (is the DISK model installed?)");
    assert!(run.trials.iter().all(|t| t.error.is_none()), "no trial errors");
    let (cascade, staged) = (
        good_count(&run.trials, "cascade"),
        good_count(&run.trials, "cascade-disk"),
    );
    // Measured: 2 more of the 10 scales Good.
    assert!(staged > cascade, "cascade-disk {staged} Good, cascade {cascade}");
}

fn page_crop(rect: Rect) -> Mat {
    let page = folio_vision::images::read_bgr(&references().join("landscape/aitzgorri.jpg")).expect("page");
    let mut gray = Mat::default();
    imgproc::cvt_color_def(&page, &mut gray, imgproc::COLOR_BGR2GRAY).expect("gray");
    Mat::roi(&gray, rect).expect("roi").try_clone().expect("copy")
}

#[test]
fn the_superpoint_runner_decodes_a_graph_of_the_published_architecture() {
    let store = ModelStore::in_user_cache_dir();
    let mut network = SuperPoint::load(&store, "superpoint-random.onnx", 2)
        .expect("random-weight SuperPoint (run scripts/models/fetch.py)");
    // Neither side a multiple of 8, so the runner pads.
    let (width, height) = (301, 203);
    let image = page_crop(Rect::new(1000, 700, width, height));
    let found = network.detect(&image, None, 150).expect("detect");
    assert!(
        !found.points.is_empty() && found.points.len() <= 150,
        "{} points",
        found.points.len()
    );
    for p in &found.points {
        assert!(
            p.x >= 4.0 && p.y >= 4.0 && p.x < (width - 4) as f32 && p.y < (height - 4) as f32,
            "{p:?}"
        );
        assert_eq!((p.x.fract(), p.y.fract()), (0.0, 0.0), "keypoints are pixels");
    }
    assert!(found.scores.windows(2).all(|w| w[0] >= w[1]), "strongest first");
    assert_eq!(found.descriptors.len(), found.points.len() * superpoint::DESCRIPTOR_DIM);
    for descriptor in found.descriptors.chunks(superpoint::DESCRIPTOR_DIM) {
        let norm = descriptor.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4, "unit descriptors, got {norm}");
    }
    let mut left_half = Mat::new_rows_cols_with_default(height, width, core::CV_8UC1, Scalar::all(0.0)).expect("mask");
    imgproc::rectangle(
        &mut left_half,
        Rect::new(0, 0, width / 2, height),
        Scalar::all(255.0),
        imgproc::FILLED,
        imgproc::LINE_8,
        0,
    )
    .expect("fill");
    let masked = network.detect(&image, Some(&left_half), 150).expect("detect");
    assert!(!masked.points.is_empty());
    assert!(
        masked.points.iter().all(|p| p.x < (width / 2) as f32),
        "only where the mask is set"
    );
}

#[test]
fn a_graph_of_another_contract_is_refused_naming_its_file() {
    let store = ModelStore::in_user_cache_dir();
    let mut wrong = SuperPoint::load(&store, "xfeat.onnx", 2).expect("XFeat model (run scripts/models/fetch.py)");
    let message = wrong
        .detect(&page_crop(Rect::new(0, 0, 64, 64)), None, 10)
        .expect_err("XFeat's outputs are not SuperPoint's")
        .to_string();
    assert!(
        message.contains("xfeat.onnx") && message.contains("[1, 65,"),
        "{message}"
    );
}
