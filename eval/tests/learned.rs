//! The learned methods with the real XFeat, LighterGlue, DISK and DISK-LightGlue weights
//! (exported to ONNX by the set-up), on real pages:
//! - `xfeat-mnn` on fragments turned through the rotation experiment: at the turns it searches
//!   (0 and 180 degrees among the experiment's) every fragment is located Good, and most of the
//!   other angles too, within XFeat's tolerance of about 20 degrees;
//! - LighterGlue on XFeat's keypoints, and LightGlue on DISK's and on ALIKED's, match a crop of
//!   a page to a larger crop around it at the true offset, and most of ALIKED-n16rot's matches
//!   of the crop turned by 90 degrees are still at the true position;
//! - the ALIKED runner keeps its keypoints inside the border and the mask, refines them below a
//!   pixel, gives unit descriptors, and takes images smaller than its 64-pixel minimum;
//! - `xfeat-lighterglue` locates more strongly damaged, shrunken fragments than `xfeat-mnn`,
//!   and `cascade-disk` more very strongly damaged, shrunken ones than `cascade`;
//! - the SuperPoint runner decodes a graph of the published architecture (random weights, as
//!   no registry has the real ones): coordinates, border, mask, descriptors, wrong graphs; the
//!   SuperGlue runner reads one of its published architecture (random weights too).

use folio_eval::bench::{run_bench, BenchConfig, Trial};
use folio_eval::damage::DamageLevel;
use folio_eval::documents::{discover_documents, select_documents};
use folio_eval::experiment::Experiment;
use folio_eval::metrics::Grade;
use folio_eval::tear::TearParams;
use folio_vision::cache::FeatureCache;
use folio_vision::learned::aliked::{self, Aliked, AlikedVariant};
use folio_vision::learned::disk::{self, Disk};
use folio_vision::learned::glue::{Glue, GlueKind, KeypointSet};
use folio_vision::learned::keypoints::Keypoints;
use folio_vision::learned::superpoint::{self, SuperPoint};
use folio_vision::learned::xfeat::{self, XFeat};
use folio_vision::methods::learned::{ALIKED_LIGHTGLUE_FILE, DISK_LIGHTGLUE_FILE, LIGHTERGLUE_FILE};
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
    detect: impl FnMut(&Mat) -> Keypoints,
    matcher: &mut Glue,
    min_matches: usize,
    min_share: f64,
) {
    assert_matches_at_the_true_position(detect, matcher, (320, 240), false, min_matches, min_share);
}

/// [`assert_matches_at_the_true_offset`] with a crop of `crop_size` (the larger crop twice
/// as wide and high), turned by 90 degrees clockwise before detection when `turned`.
fn assert_matches_at_the_true_position(
    mut detect: impl FnMut(&Mat) -> Keypoints,
    matcher: &mut Glue,
    (crop_w, crop_h): (i32, i32),
    turned: bool,
    min_matches: usize,
    min_share: f64,
) {
    let view = Rect::new(1200, 800, 2 * crop_w, 2 * crop_h);
    // Not multiples of 8 or 16, so the networks' cells fall differently on the two crops.
    let (dx, dy) = (150, 110);
    let crop = Rect::new(view.x + dx, view.y + dy, crop_w, crop_h);
    let mut small_image = page_crop(crop);
    if turned {
        let mut rotated = Mat::default();
        core::rotate(&small_image, &mut rotated, core::ROTATE_90_CLOCKWISE).expect("rotate");
        small_image = rotated;
    }
    let small_size = (small_image.cols(), small_image.rows());
    let (mut small, large) = (detect(&small_image), detect(&page_crop(view)));
    if turned {
        // Back into the crop's own pixels: a turned pixel (u, v) shows the crop's (v, h − 1 − u).
        for p in &mut small.points {
            *p = opencv::core::Point2f::new(p.y, crop.height as f32 - 1.0 - p.x);
        }
    }
    let pairs = matcher
        .match_sets(
            &KeypointSet {
                points: &small.points,
                scores: &small.scores,
                descriptors: &small.descriptors,
                image_size: small_size,
            },
            &KeypointSet {
                points: &large.points,
                scores: &large.scores,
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
    let mut matcher = Glue::load(&store, LIGHTERGLUE_FILE, GlueKind::LightGlue, xfeat::DESCRIPTOR_DIM, 2)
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
    let mut matcher = Glue::load(
        &store,
        DISK_LIGHTGLUE_FILE,
        GlueKind::LightGlue,
        disk::DESCRIPTOR_DIM,
        2,
    )
    .expect("DISK LightGlue model (run scripts/models/fetch.py)");
    assert_matches_at_the_true_offset(
        |image| network.detect(image, None, 512).expect("detect"),
        &mut matcher,
        100,
        0.95,
    );
}

#[test]
fn lightglue_matches_aliked_keypoints_of_a_crop_to_the_page_around_it_upright_and_turned() {
    let store = ModelStore::in_user_cache_dir();
    let mut network =
        Aliked::load(&store, AlikedVariant::N16Rot, 2).expect("ALIKED-n16rot models (run scripts/models/fetch.py)");
    let mut matcher = Glue::load(
        &store,
        ALIKED_LIGHTGLUE_FILE,
        GlueKind::LightGlue,
        aliked::DESCRIPTOR_DIM,
        2,
    )
    .expect("ALIKED LightGlue model (run scripts/models/fetch.py)");
    let mut detect = |image: &Mat| network.detect(image, None, 512).expect("detect");
    // ALIKED's scores are lower on small images: a 320 × 240 crop of this page has 38
    // keypoints above its threshold of 0.2 (the package's own ALIKED finds the same), a
    // 480 × 360 one 318.
    assert_matches_at_the_true_position(&mut detect, &mut matcher, (480, 360), false, 100, 0.95);
    // Turned, fewer: LightGlue's positional encoding is not rotation-invariant (measured: 38 of
    // 67 matches right; 43 of 58 in a Python replica of this runner), which is why the methods
    // still turn fragments.
    assert_matches_at_the_true_position(&mut detect, &mut matcher, (480, 360), true, 30, 0.5);
}

#[test]
fn the_aliked_runner_keeps_to_border_and_mask_refines_and_takes_small_images() {
    let store = ModelStore::in_user_cache_dir();
    let mut network =
        Aliked::load(&store, AlikedVariant::N16, 2).expect("ALIKED-n16 models (run scripts/models/fetch.py)");
    let (width, height) = (501, 403);
    let image = page_crop(Rect::new(1000, 700, width, height));
    let found = network.detect(&image, None, 300).expect("detect");
    assert!(
        found.points.len() > 100 && found.points.len() <= 300,
        "{} points",
        found.points.len()
    );
    assert!(found
        .points
        .iter()
        .all(|p| p.x >= 1.0 && p.y >= 1.0 && p.x <= (width - 2) as f32 && p.y <= (height - 2) as f32));
    assert!(
        found.points.iter().any(|p| p.x.fract() != 0.0),
        "soft-argmax moves keypoints off whole pixels"
    );
    assert!(found.scores.windows(2).all(|w| w[0] >= w[1]) && found.scores.iter().all(|&s| s > 0.2));
    assert_unit_descriptors(&found, aliked::DESCRIPTOR_DIM);
    let masked = network
        .detect(&image, Some(&left_half_mask(width, height)), 300)
        .expect("detect");
    assert!(!masked.points.is_empty());
    assert!(
        masked.points.iter().all(|p| p.x < (width / 2) as f32 + 2.0),
        "only where the mask is set"
    );
    let tiny = network
        .detect(&page_crop(Rect::new(1000, 700, 40, 50)), None, 50)
        .expect("a 40 × 50 image");
    assert!(tiny.points.iter().all(|p| p.x < 40.0 && p.y < 50.0));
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
    assert_unit_descriptors(&found, superpoint::DESCRIPTOR_DIM);
    let masked = network
        .detect(&image, Some(&left_half_mask(width, height)), 150)
        .expect("detect");
    assert!(!masked.points.is_empty());
    assert!(
        masked.points.iter().all(|p| p.x < (width / 2) as f32),
        "only where the mask is set"
    );
}

/// `found` has one descriptor of `dim` values per point, each of unit length.
fn assert_unit_descriptors(found: &Keypoints, dim: usize) {
    assert_eq!(found.descriptors.len(), found.points.len() * dim);
    for descriptor in found.descriptors.chunks(dim) {
        let norm = descriptor.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4, "unit descriptors, got {norm}");
    }
}

/// A mask of the left half of a `width` × `height` image.
fn left_half_mask(width: i32, height: i32) -> Mat {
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
    left_half
}

#[test]
fn the_superglue_runner_reads_a_graph_of_the_published_architecture() {
    let store = ModelStore::in_user_cache_dir();
    let mut network = SuperPoint::load(&store, "superpoint-random.onnx", 2)
        .expect("random-weight SuperPoint (run scripts/models/fetch.py)");
    let mut matcher = Glue::load(
        &store,
        "superglue-random.onnx",
        GlueKind::SuperGlue,
        superpoint::DESCRIPTOR_DIM,
        2,
    )
    .expect("random-weight SuperGlue (run scripts/models/fetch.py)");
    let (small, large) = (Rect::new(1150, 810, 200, 150), Rect::new(1000, 700, 400, 300));
    let (a, b) = (
        network.detect(&page_crop(small), None, 120).expect("detect"),
        network.detect(&page_crop(large), None, 200).expect("detect"),
    );
    fn set(k: &Keypoints, rect: Rect) -> KeypointSet<'_> {
        KeypointSet {
            points: &k.points,
            scores: &k.scores,
            descriptors: &k.descriptors,
            image_size: (rect.width, rect.height),
        }
    }
    // Random weights match nothing in particular: the contract is what is checked. Every pair
    // is one of each side, no point twice, above the threshold asked for.
    let pairs = matcher
        .match_sets(&set(&a, small), &set(&b, large), 0.0)
        .expect("match");
    assert!(!pairs.is_empty());
    assert!(pairs.iter().all(|p| p.a < a.points.len() && p.b < b.points.len()));
    assert!(pairs.iter().all(|p| p.score > 0.0 && p.score <= 1.0));
    let mut seen_a: Vec<usize> = pairs.iter().map(|p| p.a).collect();
    seen_a.sort_unstable();
    seen_a.dedup();
    assert_eq!(seen_a.len(), pairs.len(), "mutual: each point at most once");
    let strict = matcher
        .match_sets(&set(&a, small), &set(&b, large), 0.2)
        .expect("match");
    assert!(strict.iter().all(|p| p.score > 0.2) && strict.len() <= pairs.len());
    let missing_scores = KeypointSet {
        scores: &a.scores[1..],
        ..set(&a, small)
    };
    let message = matcher
        .match_sets(&missing_scores, &set(&b, large), 0.2)
        .expect_err("a score short")
        .to_string();
    assert!(message.contains("superglue-random.onnx"), "{message}");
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
