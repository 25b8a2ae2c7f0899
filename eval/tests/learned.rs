//! The learned methods with the real XFeat, LighterGlue, DISK and DISK-LightGlue weights
//! (exported to ONNX by the set-up), on real pages:
//! - the 8-bit XFeat finds the fp32 graph's keypoints with nearly its descriptors;
//! - `xfeat-mnn` on fragments turned through the rotation experiment: at the turns it searches
//!   (0 and 180 degrees among the experiment's) every fragment is located Good, and most of the
//!   other angles too, within XFeat's tolerance of about 20 degrees; `xfeat-mnn-int8` every
//!   upright one and most of the others;
//! - LighterGlue on XFeat's keypoints, and LightGlue on DISK's and on ALIKED's, match a crop of
//!   a page to a larger crop around it at the true offset, and most of ALIKED-n16rot's matches
//!   of the crop turned by 90 degrees are still at the true position;
//! - the ALIKED runner keeps its keypoints inside the border and the mask, refines them below a
//!   pixel, gives unit descriptors, and takes images smaller than its 64-pixel minimum;
//! - `xfeat-lighterglue` locates more strongly damaged, shrunken fragments than `xfeat-mnn`,
//!   and `cascade-disk` more very strongly damaged, shrunken ones than `cascade`;
//! - the SuperPoint runner decodes a graph of the published architecture (random weights, as
//!   no registry has the real ones): coordinates, border, mask, descriptors, wrong graphs; the
//!   SuperGlue runner reads one of its published architecture (random weights too);
//! - the SE2-LoFTR runner, on its two graphs of the published architecture (random weights),
//!   finds the matches SE2-LoFTR's own code finds on the same pair, most of them at the true
//!   offset, and keeps to the cells of an image that is not a multiple of 32; `se2loftr` on
//!   them places a fragment turned by 90 degrees;
//! - a learned method's template keypoints are cached on disk and a second index reads them.

use folio_core::job::{CancelToken, Progress};
use folio_eval::bench::{run_bench, BenchConfig, Trial};
use folio_eval::damage::{DamageFamily, DamageLevel};
use folio_eval::documents::{discover_documents, select_documents};
use folio_eval::experiment::Experiment;
use folio_eval::metrics::Grade;
use folio_eval::tear::TearParams;
use folio_vision::cache::FeatureCache;
use folio_vision::learned::aliked::{self, Aliked, AlikedVariant};
use folio_vision::learned::disk::{self, Disk};
use folio_vision::learned::glue::{Glue, GlueKind, KeypointSet};
use folio_vision::learned::keypoints::Keypoints;
use folio_vision::learned::network::{ALIKED_LIGHTGLUE_FILE, DISK_LIGHTGLUE_FILE, LIGHTERGLUE_FILE};
use folio_vision::learned::se2loftr_graphs::{DenseMatch, Se2Loftr};
use folio_vision::learned::superpoint::{self, SuperPoint};
use folio_vision::learned::xfeat::{self, XFeat, XFeatWeights};
use folio_vision::onnx::ModelStore;
use opencv::core::{self, Mat, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use std::path::{Path, PathBuf};

/// Runs `config` without the feature cache; `missing` says which model the failure points to.
fn bench(config: &BenchConfig, missing: &str) -> folio_eval::bench::BenchRun {
    run_bench(
        config,
        &FeatureCache::disabled(),
        &Progress::silent(),
        &CancelToken::new(),
    )
    .expect(missing)
}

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
        family: DamageFamily::Classic,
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
    let config = two_documents_config(
        &["xfeat-mnn", "xfeat-mnn-int8"],
        DamageLevel::None,
        Experiment::Rotation,
    );
    let run = bench(&config, "bench (are the XFeat models installed?)");
    assert!(run.trials.iter().all(|t| t.error.is_none()), "no trial errors");
    let good = |method: &str, keep: &dyn Fn(&Trial) -> bool| {
        let kept: Vec<&Trial> = run.trials.iter().filter(|t| t.method == method && keep(t)).collect();
        kept.iter().filter(|t| t.grade == Grade::Good).count() as f64 / kept.len() as f64
    };
    let searched = good("xfeat-mnn", &|t| t.value == 0.0 || t.value == 180.0);
    assert_eq!(searched, 1.0, "every fragment at 0 and 180 degrees is Good");
    // Seen by the 8-bit XFeat, the small form fragment turned by 180° is not found, so only
    // the upright fragments are asserted for it.
    let upright = good("xfeat-mnn-int8", &|t| t.value == 0.0);
    assert_eq!(upright, 1.0, "every upright fragment is Good in 8 bits");
    // Measured: 31 and 32 of the 40 trials Good.
    for method in ["xfeat-mnn", "xfeat-mnn-int8"] {
        let all = good(method, &|_| true);
        assert!(all >= 0.6, "{method}: {all:.2} of all turns Good");
    }
}

#[test]
fn the_8_bit_xfeat_finds_the_fp32_keypoints_with_nearly_the_same_descriptors() {
    let store = ModelStore::in_user_cache_dir();
    let mut float = XFeat::load(&store, XFeatWeights::Float32, 2).expect("XFeat model (run scripts/models/fetch.py)");
    let mut int8 = XFeat::load(&store, XFeatWeights::Int8, 2).expect("8-bit XFeat model (run scripts/models/fetch.py)");
    let image = page_crop(Rect::new(1000, 700, 500, 380));
    let (reference, quantized) = (
        float.detect(&image, None, 512).expect("fp32 detect"),
        int8.detect(&image, None, 512).expect("int8 detect"),
    );
    assert_eq!(quantized.points.len(), 512, "the crop has 512 keypoints");
    let dim = xfeat::DESCRIPTOR_DIM;
    let mut cosines: Vec<f32> = quantized
        .points
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let j = reference
                .points
                .iter()
                .position(|q| (q.x - p.x).abs() <= 1.0 && (q.y - p.y).abs() <= 1.0)?;
            let (a, b) = (
                &quantized.descriptors[i * dim..(i + 1) * dim],
                &reference.descriptors[j * dim..(j + 1) * dim],
            );
            Some(a.iter().zip(b).map(|(x, y)| x * y).sum())
        })
        .collect();
    // Measured: 445 of the 8-bit XFeat's 512 keypoints within a pixel of an fp32 one, their
    // descriptors' cosine 0.995 in the median.
    assert!(
        cosines.len() >= 384,
        "{} of 512 keypoints within a pixel of fp32's",
        cosines.len()
    );
    cosines.sort_by(f32::total_cmp);
    let median = cosines[cosines.len() / 2];
    assert!(median >= 0.95, "median descriptor cosine {median}");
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
    let mut network = XFeat::load(&store, XFeatWeights::Float32, 2).expect("XFeat model (run scripts/models/fetch.py)");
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
    let run = bench(&config, "bench (are the XFeat models installed?)");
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
    let run = bench(&config, "bench (is the DISK model installed?)");
    assert!(run.trials.iter().all(|t| t.error.is_none()), "no trial errors");
    let (cascade, staged) = (
        good_count(&run.trials, "cascade"),
        good_count(&run.trials, "cascade-disk"),
    );
    // Measured: 2 more of the 10 scales Good.
    assert!(staged > cascade, "cascade-disk {staged} Good, cascade {cascade}");
}

/// `piece` (gray) as a BGRA fragment whose alpha leaves out a 40-pixel triangle at its top-left
/// corner, as if torn off.
fn cut_out_with_a_corner_torn_off(piece: &Mat) -> Mat {
    let mut mask =
        Mat::new_rows_cols_with_default(piece.rows(), piece.cols(), core::CV_8UC1, Scalar::all(255.0)).expect("mask");
    let corner = core::Vector::<core::Point>::from_iter([
        core::Point::new(0, 0),
        core::Point::new(40, 0),
        core::Point::new(0, 40),
    ]);
    imgproc::fill_convex_poly(&mut mask, &corner, Scalar::all(0.0), imgproc::LINE_8, 0).expect("corner");
    let mut channels = core::Vector::<Mat>::new();
    for _ in 0..3 {
        channels.push(piece.clone());
    }
    channels.push(mask);
    let mut bgra = Mat::default();
    core::merge(&channels, &mut bgra).expect("merge");
    bgra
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

const SE2LOFTR_COARSE_RANDOM: &str = "se2loftr-coarse-random.onnx";
const SE2LOFTR_FINE_RANDOM: &str = "se2loftr-fine-random.onnx";

/// The pair the SE2-LoFTR export matched with the package's own code (`export_se2loftr.py`):
/// the two images, the crop's offset and the matches (x0, y0, x1, y1, confidence).
struct Se2LoftrReference {
    image0: Mat,
    image1: Mat,
    offset: (f32, f32),
    threshold: f32,
    matches: Vec<[f32; 5]>,
}

fn se2loftr_reference(store: &ModelStore) -> Se2LoftrReference {
    let path = store.dir().join("se2loftr-coarse-random.reference.json");
    let text = std::fs::read_to_string(&path).expect("SE2-LoFTR reference pair (run scripts/models/fetch.py)");
    let json: serde_json::Value = serde_json::from_str(&text).expect("reference JSON");
    let image = |key: &str| {
        let gray: Vec<u8> = json[key]["gray"]
            .as_array()
            .expect("pixels")
            .iter()
            .map(|v| v.as_u64().expect("gray value") as u8)
            .collect();
        let height = json[key]["height"].as_i64().expect("height") as i32;
        Mat::from_slice(&gray)
            .expect("mat")
            .reshape(1, height)
            .expect("reshape")
            .try_clone()
            .expect("copy")
    };
    let number = |v: &serde_json::Value| v.as_f64().expect("number") as f32;
    Se2LoftrReference {
        image0: image("image0"),
        image1: image("image1"),
        offset: (number(&json["offset"][0]), number(&json["offset"][1])),
        threshold: number(&json["threshold"]),
        matches: json["matches"]
            .as_array()
            .expect("matches")
            .iter()
            .map(|m| std::array::from_fn(|k| number(&m[k])))
            .collect(),
    }
}

/// The reference pair and the runner on the set-up's random-weight graphs.
fn random_se2loftr() -> (Se2LoftrReference, Se2Loftr) {
    let store = ModelStore::in_user_cache_dir();
    let network = Se2Loftr::load(&store, SE2LOFTR_COARSE_RANDOM, SE2LOFTR_FINE_RANDOM, 2)
        .expect("SE2-LoFTR random-weight graphs (run scripts/models/fetch.py)");
    (se2loftr_reference(&store), network)
}

/// Checks that at least half of `matches` put image 0's point at `offset` from image 1's,
/// within 4 px.
fn assert_mostly_at(matches: &[DenseMatch], offset: (f32, f32)) {
    let on_offset = matches
        .iter()
        .filter(|m| ((m.b.x - m.a.x - offset.0).powi(2) + (m.b.y - m.a.y - offset.1).powi(2)).sqrt() <= 4.0)
        .count();
    assert!(
        on_offset * 2 >= matches.len(),
        "{on_offset} of {} at the offset",
        matches.len()
    );
}

#[test]
fn the_se2loftr_runner_finds_the_matches_of_se2loftr_s_own_code() {
    let (reference, mut network) = random_se2loftr();
    let matches = network
        .match_pair(&reference.image0, &reference.image1, reference.threshold)
        .expect("match");
    // The same cells (image 0's points are their corners) and the same fine positions.
    let reproduced = reference
        .matches
        .iter()
        .filter(|r| {
            matches
                .iter()
                .any(|m| (m.a.x, m.a.y) == (r[0], r[1]) && (m.b.x - r[2]).abs() < 0.05 && (m.b.y - r[3]).abs() < 0.05)
        })
        .count();
    // Measured: all 63 of the package's matches, no other.
    assert!(
        reference.matches.len() >= 40,
        "{} reference matches",
        reference.matches.len()
    );
    assert!(
        reproduced as f64 >= 0.95 * reference.matches.len() as f64 && matches.len() <= reference.matches.len() + 3,
        "{reproduced} of {} reference matches reproduced, {} found",
        reference.matches.len(),
        matches.len()
    );
    // Measured: about two thirds within 4 px of the crop's offset, even with random weights.
    assert_mostly_at(&matches, reference.offset);
}

#[test]
fn the_se2loftr_runner_keeps_to_the_cells_of_an_image_of_any_size() {
    let (reference, mut network) = random_se2loftr();
    // 150 × 115: padded to 160 × 128, the padding and a 2-cell border never matched.
    let (width, height) = (150, 115);
    let image0 = Mat::roi(&reference.image0, Rect::new(0, 0, width, height))
        .expect("roi")
        .try_clone()
        .expect("copy");
    let matches = network
        .match_pair(&image0, &reference.image1, reference.threshold)
        .expect("match");
    // Measured: 63 matches, 46 of them at the crop's offset.
    assert!(matches.len() >= 20, "{} matches", matches.len());
    let (cells_w, cells_h) = ((width as f32 / 8.0).ceil(), (height as f32 / 8.0).ceil());
    let (image1_w, image1_h) = (reference.image1.cols() as f32, reference.image1.rows() as f32);
    for m in &matches {
        let (column, row) = (m.a.x / 8.0, m.a.y / 8.0);
        assert!(column.fract() == 0.0 && row.fract() == 0.0, "{m:?} is on the 8 px grid");
        assert!(
            (2.0..cells_w - 2.0).contains(&column) && (2.0..cells_h - 2.0).contains(&row),
            "{m:?} inside the border"
        );
        assert!(
            (0.0..image1_w).contains(&m.b.x) && (0.0..image1_h).contains(&m.b.y),
            "{m:?} inside image 1"
        );
        assert!(m.confidence > reference.threshold && m.confidence <= 1.0, "{m:?}");
    }
    assert_mostly_at(&matches, reference.offset);
}

#[test]
fn se2loftr_locates_a_fragment_turned_by_a_right_angle_with_the_random_weight_graphs() {
    use folio_vision::matcher::Matcher;
    use folio_vision::methods::se2loftr::Se2LoftrMethod;
    use folio_vision::methods::SearchSettings;
    use folio_vision::{FragmentImage, Template};
    let page = page_crop(Rect::new(900, 600, 640, 480));
    let template = Template::from_image("page crop", &page).expect("template");
    // A 240 × 200 piece at (200, 152) with a corner torn off, turned by 90° clockwise. Random
    // weights match only content that lies on the same 8 px cells in both images, so the
    // piece's corner is on a cell corner: the search's turn by 270° puts it back exactly.
    let piece = Mat::roi(&page, Rect::new(200, 152, 240, 200))
        .expect("roi")
        .try_clone()
        .expect("copy");
    let mut turned = Mat::default();
    core::rotate(
        &cut_out_with_a_corner_torn_off(&piece),
        &mut turned,
        core::ROTATE_90_CLOCKWISE,
    )
    .expect("rotate");
    let fragment = FragmentImage::from_bgra("turned piece", &turned).expect("fragment");
    // Random weights give confidences far below the official threshold: every mutual best
    // counts; and their features describe only the finer texture: the fragment at full size.
    let random = Se2LoftrMethod::with_graphs(SE2LOFTR_COARSE_RANDOM, SE2LOFTR_FINE_RANDOM);
    let method = Se2LoftrMethod {
        threshold: 0.0,
        search: SearchSettings {
            working_scale: 1.0,
            ..random.search.clone()
        },
        ..random
    };
    let mut index = method
        .index_template(&template, &FeatureCache::disabled())
        .expect("index (run scripts/models/fetch.py)");
    let located = index.locate(&fragment).expect("locate").expect("a pose");
    // A turned pixel (u, v) shows the piece's (v, 199 − u), at (200, 152) in the page.
    let error = [(0.0, 0.0), (199.0, 0.0), (199.0, 239.0), (0.0, 239.0)]
        .iter()
        .map(|&(u, v)| {
            let p = located.pose.apply(nalgebra::Point2::new(u, v));
            ((p.x - (200.0 + v)).powi(2) + (p.y - (152.0 + 199.0 - u)).powi(2)).sqrt()
        })
        .sum::<f64>()
        / 4.0;
    // Measured: 1.9 px, 35 inliers, verified at 0.45 (at the search's turn by 270°).
    assert!(error < 8.0, "mean corner error {error:.1} px");
}

#[test]
fn a_learned_methods_template_keypoints_are_cached_and_read_back() {
    use folio_vision::matcher::Matcher;
    use folio_vision::methods::learned_keypoints::LearnedMethod;
    use folio_vision::{FragmentImage, Template};
    let page = page_crop(Rect::new(400, 300, 960, 720));
    let template = Template::from_image("page crop", &page).expect("template");
    let piece = Mat::roi(&page, Rect::new(300, 200, 240, 200))
        .expect("roi")
        .try_clone()
        .expect("copy");
    let fragment = FragmentImage::from_bgra("piece", &cut_out_with_a_corner_torn_off(&piece)).expect("fragment");
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = FeatureCache::at(dir.path().to_path_buf());
    let method = LearnedMethod::xfeat_mnn();
    let entries = || -> Vec<(PathBuf, std::time::SystemTime)> {
        std::fs::read_dir(dir.path())
            .expect("cache folder")
            .map(|entry| {
                let path = entry.expect("entry").path();
                let written = std::fs::metadata(&path).and_then(|m| m.modified()).expect("mtime");
                (path, written)
            })
            .collect()
    };
    let first = method
        .index_template(&template, &cache)
        .expect("index (run scripts/models/fetch.py)")
        .locate(&fragment)
        .expect("locate")
        .expect("a pose");
    let written = entries();
    assert_eq!(written.len(), 1, "one entry: {written:?}");
    assert_eq!(written[0].0.extension().and_then(|e| e.to_str()), Some("keypoints"));
    let second = method
        .index_template(&template, &cache)
        .expect("index from the cache")
        .locate(&fragment)
        .expect("locate")
        .expect("a pose");
    assert_eq!(
        entries(),
        written,
        "the second index reads the entry and leaves it alone"
    );
    assert_eq!(first.pose, second.pose, "the same keypoints give the same pose");
    assert!((first.pose.apply(nalgebra::Point2::new(0.0, 0.0)) - nalgebra::Point2::new(300.0, 200.0)).norm() < 3.0);
}
