//! The learned-feature methods: keypoints and descriptors of XFeat
//! ([`crate::learned::xfeat`]) or DISK ([`crate::learned::disk`]) paired by mutual nearest
//! neighbour, a RANSAC similarity fit and pixel verification of each hypothesis (`xfeat-mnn`);
//! `xfeat-lighterglue`, `disk-lightglue`, `aliked-lightglue` and `superpoint-superglue` add the
//! network's learned matcher ([`crate::learned::glue`]) where that is not enough.
//!
//! No network is rotation- or scale-invariant, so both are searched. The template's features
//! are computed once at full, half and quarter size and pooled (points mapped back to full-size
//! template pixels), which covers fragments down to a quarter of the template's scale. The
//! fragment, enlarged first when it is small ([`super::turned_search`]), is tried at several
//! turns (the networks tolerate about 20 degrees) and the best-verified pose wins; a pose that
//! verifies well enough ends the search early. Mostly the template is upright and the fragment
//! is turned by 0, 90, 180 and 270 degrees, then by the diagonals (ALIKED-n16rot, trained on
//! turned images, needs only the right angles). `xfeat-mnn` indexes its
//! template at the four right angles as well (each turn matched on its own), so the fragment
//! needs only two turns, upright and at 45 degrees, and one more, turned by the pose found,
//! when that pose came from views turned far apart.
//!
//! LighterGlue matching a small fragment against the whole page does poorly: most template
//! points have no counterpart and its positional encoding sees one page-sized image. So the
//! LightGlue methods use it where it is strong, on two views that overlap: when no pose
//! verified well enough, the leading hypotheses of the search each say where the fragment lies;
//! the template is cut there (with a margin), turned and scaled into the fragment's frame, and
//! LightGlue matches the fragment against that view. Its matches are fitted and verified like
//! the others.

use super::turned_search::{
    map_point, search_turns, turned_by_right_angle, warp, PoseSearch, SearchSettings, TurnedFragment,
    MAX_NETWORK_SIDE_PX,
};
use crate::cache::FeatureCache;
use crate::learned::aliked::AlikedVariant;
use crate::learned::glue::{Glue, GlueKind, KeypointSet};
use crate::learned::keypoints::{Keypoints, PooledKeypoints};
use crate::learned::mutual_nn::mutual_nearest;
use crate::learned::network::{Extractor, FeatureNetwork, SUPERGLUE_FILE};
use crate::learned::superpoint;
use crate::learned::xfeat::XFeatWeights;
use crate::matcher::{Matcher, TemplateIndex};
use crate::morphology::morph;
use crate::onnx::ModelStore;
use crate::resize::resize_by;
use crate::verify::VerificationPyramid;
use crate::{FragmentImage, Template, VisionError};
use folio_core::{Located, Similarity2};
use opencv::core::{self, Mat, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use serde::Serialize;
use serde_json::json;
use std::ops::Range;

/// The right angles, degrees.
const RIGHT_ANGLES: [f64; 4] = [0.0, 90.0, 180.0, 270.0];
/// The diagonals, degrees.
const DIAGONALS: [f64; 4] = [45.0, 135.0, 225.0, 315.0];

/// The learned matcher (LightGlue, or SuperGlue for SuperPoint) on the template around each
/// leading hypothesis.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct LightGlueRefinement {
    /// Hypotheses refined, best-verified first.
    pub hypotheses: usize,
    /// Margin of the template view around the fragment, as a fraction of its size per side.
    pub margin: f64,
    /// Keypoints kept from the fragment and from the view.
    pub top_k: usize,
    /// Least match probability of a pair (the matcher's own default).
    pub min_probability: f32,
}

/// Settings of a learned-feature method.
#[derive(Debug, Clone, Serialize)]
pub struct LearnedMethod {
    /// The name used on the command line and in reports.
    #[serde(skip)]
    pub name: &'static str,
    /// One line on what the method does.
    #[serde(skip)]
    pub summary: &'static str,
    /// The keypoint network.
    pub features: FeatureNetwork,
    /// The network the template is indexed with when it is not `features`: the same network at
    /// another precision, whose descriptors are comparable (the template is indexed once per
    /// page, so its precision costs little).
    pub template_features: Option<FeatureNetwork>,
    /// Least cosine similarity of a mutual nearest neighbour pair.
    pub min_similarity: f32,
    /// LightGlue where mutual nearest neighbours found no pose good enough (`None`: not
    /// used).
    pub refinement: Option<LightGlueRefinement>,
    /// Keypoints kept from the full-size template; the smaller sizes keep proportionally fewer.
    pub template_top_k: usize,
    /// Keypoints kept from a fragment.
    pub fragment_top_k: usize,
    /// Template sizes whose features are pooled, as shares of the template (shrunk first to
    /// [`MAX_NETWORK_SIDE_PX`] when it is larger).
    pub template_scales: Vec<f64>,
    /// Turns of the template whose features are pooled too, degrees (each size at each turn).
    /// Every turn of the fragment is then matched against all of them at once, so that
    /// `turns_deg` needs to cover only the angles between them: one network run on the
    /// fragment instead of one per right angle, for a product against four times the points.
    pub template_turns_deg: Vec<f64>,
    /// How the fragment is prepared and its poses fitted and judged.
    #[serde(flatten)]
    pub search: SearchSettings,
    /// Turns of the fragment tried, in order, degrees; the search stops at the first that
    /// verifies well enough. With an upright template the right angles come first and the
    /// diagonals catch fragments turned too far from all four for the network; with the
    /// template at the four right angles, the fragment upright and at 45° do the same.
    pub turns_deg: Vec<f64>,
    /// A best pose whose angle is further than this from every pairing of a fragment turn
    /// tried and a template turn (degrees) came from features seen turned that far apart, and
    /// has few inliers and an imprecise angle: the fragment is then matched once more, turned
    /// upright by that angle. `None`: never.
    pub realign_beyond_deg: Option<f64>,
}

impl LearnedMethod {
    /// `xfeat-mnn`: XFeat and mutual nearest neighbours only. XFeat is cheap enough on a page
    /// to index the template at the four right angles, which leaves two turns of the fragment.
    pub fn xfeat_mnn() -> Self {
        Self {
            name: "xfeat-mnn",
            summary: "XFeat (ONNX) + mutual nearest neighbour + RANSAC similarity, template at 3 sizes and 4 right angles, fragment upright and at 45 degrees, verified",
            features: FeatureNetwork::XFeat(XFeatWeights::Float32),
            template_features: None,
            min_similarity: 0.5,
            refinement: None,
            template_top_k: 4096,
            fragment_top_k: 1024,
            template_scales: vec![1.0, 0.5, 0.25],
            template_turns_deg: RIGHT_ANGLES.to_vec(),
            search: SearchSettings::default(),
            turns_deg: vec![0.0, 45.0],
            realign_beyond_deg: Some(10.0),
        }
    }

    /// `xfeat-mnn-int8`: `xfeat-mnn` with the fragments seen by the 8-bit XFeat, about a
    /// fifth faster per fragment. The template is still indexed in fp32: that costs only once
    /// per page, and fails fewer fragments than indexing it in 8 bits too (docs/BENCHMARKS.md).
    pub fn xfeat_mnn_int8() -> Self {
        Self {
            name: "xfeat-mnn-int8",
            summary: "xfeat-mnn with the fragments seen by XFeat quantized to 8 bits (the template in fp32): faster, about as robust",
            features: FeatureNetwork::XFeat(XFeatWeights::Int8),
            template_features: Some(FeatureNetwork::XFeat(XFeatWeights::Float32)),
            ..Self::xfeat_mnn()
        }
    }

    /// `xfeat-lighterglue`: XFeat and mutual nearest neighbours, then LighterGlue around the
    /// three leading hypotheses when none verified well enough. Its search is still the one
    /// its full grid was measured with: the template upright, the fragment at eight turns.
    pub fn xfeat_lighterglue() -> Self {
        Self {
            name: "xfeat-lighterglue",
            summary: "XFeat (ONNX) + mutual nearest neighbour, fragment at up to 8 turns, then LighterGlue (ONNX) against the template around its 3 leading hypotheses when none verified well enough",
            refinement: Some(LightGlueRefinement {
                hypotheses: 3,
                margin: 0.5,
                top_k: 1024,
                min_probability: 0.1,
            }),
            ..Self::xfeat_mnn()
        }
        .with_upright_template()
    }

    /// `disk-lightglue`: DISK with mutual nearest neighbours, then DISK's LightGlue around the
    /// three leading hypotheses when none verified well enough. DISK's U-Net runs at full
    /// resolution, several times slower than XFeat's, so fragment and template are seen at
    /// half size, LightGlue gets fewer points than LighterGlue, and a pose verified at 0.15
    /// ends the search, as for ALIKED.
    pub fn disk_lightglue() -> Self {
        let xfeat = Self::xfeat_lighterglue();
        Self {
            name: "disk-lightglue",
            summary: "DISK + mutual nearest neighbour, then DISK's LightGlue (ONNX) against the template around its 3 leading hypotheses when none verified well enough",
            features: FeatureNetwork::Disk,
            template_scales: vec![0.5, 0.25, 0.125],
            refinement: xfeat.refinement.map(|r| LightGlueRefinement { top_k: 512, ..r }),
            search: SearchSettings {
                working_scale: 0.5,
                good_enough: 0.15,
                ..SearchSettings::default()
            },
            ..xfeat
        }
        .with_upright_template()
    }

    /// `aliked-lightglue`: ALIKED-n16rot with mutual nearest neighbours, the fragment at the
    /// four right angles and shrunk to 640 px, then ALIKED's LightGlue around the three leading
    /// hypotheses, with a quarter of the fragment's size as margin, when none verified well
    /// enough. n16rot was trained on turned images and finds the 45° between right angles
    /// itself, so the diagonals the other networks need are left out; the network's time grows
    /// with the pixels it sees, which the size cap and the narrower views keep down.
    pub fn aliked_lightglue() -> Self {
        let xfeat = Self::xfeat_lighterglue();
        let upright = Self {
            name: "aliked-lightglue",
            summary: "ALIKED-n16rot + mutual nearest neighbour, fragment at 4 right angles, then ALIKED's LightGlue (ONNX) against the template around its 3 leading hypotheses when none verified well enough",
            features: FeatureNetwork::Aliked(AlikedVariant::N16Rot),
            refinement: xfeat.refinement.map(|r| LightGlueRefinement { margin: 0.25, ..r }),
            search: SearchSettings {
                good_enough: 0.15,
                max_fragment_side_px: 640.0,
                ..SearchSettings::default()
            },
            ..xfeat
        }
        .with_upright_template();
        Self {
            turns_deg: RIGHT_ANGLES.to_vec(),
            ..upright
        }
    }

    /// `aliked-n16-lightglue`: `aliked-lightglue` with ALIKED-n16, trained on upright images,
    /// so the fragment is turned to the diagonals too.
    pub fn aliked_n16_lightglue() -> Self {
        Self {
            name: "aliked-n16-lightglue",
            summary:
                "aliked-lightglue with ALIKED-n16 (trained on upright images) in place of n16rot, fragment at 8 turns",
            features: FeatureNetwork::Aliked(AlikedVariant::N16),
            ..Self::aliked_lightglue()
        }
        .with_upright_template()
    }

    /// `superpoint-nn`: SuperPoint with mutual nearest neighbours, the study's SuperPoint
    /// baseline without SuperGlue. Missing until the user exports the official weights.
    pub fn superpoint_nn() -> Self {
        Self {
            name: "superpoint-nn",
            summary: "SuperPoint (ONNX, official weights exported by the user) + mutual nearest neighbour + RANSAC similarity, template at 3 sizes, fragment at up to 8 turns, verified",
            features: FeatureNetwork::SuperPoint,
            ..Self::xfeat_mnn()
        }
        .with_upright_template()
    }

    /// `superpoint-superglue`: `superpoint-nn`, then SuperGlue around the three leading
    /// hypotheses when none verified well enough. Missing until the user exports both official
    /// checkpoints.
    pub fn superpoint_superglue() -> Self {
        let lighterglue = Self::xfeat_lighterglue();
        Self {
            name: "superpoint-superglue",
            summary: "superpoint-nn, then SuperGlue (ONNX, official weights exported by the user) against the template around its 3 leading hypotheses when none verified well enough",
            refinement: lighterglue.refinement.map(|r| LightGlueRefinement {
                min_probability: GlueKind::SuperGlue.default_min_probability(),
                ..r
            }),
            ..Self::superpoint_nn()
        }
    }

    /// What the template's keypoints depend on, as the key of their cache entry: the
    /// settings, and each model file by the SHA-256 its manifest records, so that a model
    /// exported again is a new entry.
    fn template_cache_key(&self, store: &ModelStore) -> Result<String, VisionError> {
        let network = self.template_features.unwrap_or(self.features);
        let manifest = store.manifest()?;
        let models: Vec<String> = network
            .model_files()
            .into_iter()
            .map(|file| {
                let sha256 = manifest
                    .iter()
                    .find(|m| m.file == file)
                    .map_or("unrecorded", |m| &m.sha256);
                format!("{file} {sha256}")
            })
            .collect();
        Ok(format!(
            "learned-keypoints v1\n{}\n{}",
            models.join(","),
            json!({
                "network": network,
                "top_k": self.template_top_k,
                "scales": self.template_scales,
                "turns_deg": self.template_turns_deg,
                "max_side_px": MAX_NETWORK_SIDE_PX,
            })
        ))
    }

    /// The template's keypoints at every size of `template_scales` and turn of
    /// `template_turns_deg`, in full-size template pixels, one group per turn.
    fn pool_template_keypoints(
        &self,
        network: &mut Extractor,
        template: &Template,
    ) -> Result<PooledKeypoints, VisionError> {
        let (width, height) = template.size();
        let fit = (MAX_NETWORK_SIDE_PX / f64::from(width.max(height))).min(1.0);
        let sizes = self
            .template_scales
            .iter()
            .map(|&scale| {
                let resized = resize_by(&template.gray, scale * fit)?;
                let top_k = ((self.template_top_k as f64) * scale).round().max(1.0) as usize;
                let template_t_resized = Similarity2::resize_map((resized.cols(), resized.rows()), template.size());
                Ok((resized, top_k, template_t_resized))
            })
            .collect::<Result<Vec<_>, VisionError>>()?;
        let mut pooled = PooledKeypoints::default();
        for &degrees in &self.template_turns_deg {
            let start = pooled.keypoints.points.len();
            for (resized, top_k, template_t_resized) in &sizes {
                let (found, resized_t_seen) = detect_turned(network, resized, degrees, *top_k)?;
                let template_t_seen = template_t_resized.then_after(&resized_t_seen);
                let keypoints = &mut pooled.keypoints;
                keypoints
                    .points
                    .extend(found.points.iter().map(|p| map_point(&template_t_seen, *p)));
                keypoints.scores.extend(found.scores);
                keypoints.descriptors.extend(found.descriptors);
            }
            pooled.groups.push(start..pooled.keypoints.points.len());
        }
        Ok(pooled)
    }

    /// The method with the template upright and the fragment at eight turns: for networks too
    /// slow to index a page four times (DISK, ALIKED), not measured here (SuperPoint), or
    /// whose full grid was run that way (`xfeat-lighterglue`).
    fn with_upright_template(self) -> Self {
        Self {
            template_turns_deg: vec![0.0],
            turns_deg: RIGHT_ANGLES.into_iter().chain(DIAGONALS).collect(),
            realign_beyond_deg: None,
            ..self
        }
    }

    /// How far (degrees) a pose turning the fragment by `angle_deg` is from the nearest pairing
    /// of a fragment turn in `tried` with a template turn: a fragment turned by `d` matches
    /// the template turned by `t` best when the pose turns it by `d − t`.
    fn turn_offset_deg(&self, angle_deg: f64, tried: &[f64]) -> f64 {
        tried
            .iter()
            .flat_map(|fragment_deg| {
                self.template_turns_deg
                    .iter()
                    .map(move |template_deg| angle_apart_deg(angle_deg, fragment_deg - template_deg))
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The learned matcher's file and contract, when the method refines with one.
    fn matcher_file(&self) -> Option<(&'static str, GlueKind)> {
        self.refinement.map(|_| self.features.matcher())
    }
}

impl Matcher for LearnedMethod {
    fn name(&self) -> &'static str {
        self.name
    }

    fn summary(&self) -> &'static str {
        self.summary
    }

    fn settings(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    fn missing(&self) -> Option<String> {
        if let Err(reason) = crate::onnx::runtime::installed_runtime_library() {
            return Some(reason);
        }
        let store = ModelStore::in_user_cache_dir();
        let problem = self
            .features
            .model_files()
            .into_iter()
            .chain(
                self.template_features
                    .map(FeatureNetwork::model_files)
                    .unwrap_or_default(),
            )
            .chain(self.matcher_file().map(|(file, _)| file))
            .find_map(|file| store.model_path(file).err())?;
        let user_export = |path: &std::path::Path| match path.file_name()?.to_str()? {
            superpoint::MODEL_FILE => Some(("SuperPoint", "export_superpoint.py", "superpoint_v1.pth")),
            SUPERGLUE_FILE => Some(("SuperGlue", "export_superglue.py", "superglue_outdoor.pth")),
            _ => None,
        };
        Some(match &problem {
            VisionError::ModelMissing { path, .. } => match user_export(path) {
                Some((network, script, checkpoint)) => format!(
                    "{} is not installed: no registry has {network}'s weights; export the official checkpoint with scripts/models/{script} --checkpoint {checkpoint} {}",
                    path.display(),
                    path.display()
                ),
                None => problem.to_string(),
            },
            _ => problem.to_string(),
        })
    }

    fn index_template(&self, template: &Template, cache: &FeatureCache) -> Result<Box<dyn TemplateIndex>, VisionError> {
        let store = ModelStore::in_user_cache_dir();
        let template_features = self.template_features.unwrap_or(self.features);
        let mut template_network = None;
        let PooledKeypoints {
            keypoints: pooled,
            groups: turn_groups,
        } = cache.keypoints(template, &self.template_cache_key(&store)?, || {
            let network = template_network.insert(template_features.load(&store, self.search.threads)?);
            self.pool_template_keypoints(network, template)
        })?;
        if pooled.points.len() < self.search.ransac.min_inliers {
            return Err(VisionError::TemplateWithoutFeatures {
                name: template.name.clone(),
            });
        }
        let network = match (self.template_features, template_network) {
            (None, Some(loaded)) => loaded,
            _ => self.features.load(&store, self.search.threads)?,
        };
        let matcher = self
            .matcher_file()
            .map(|(file, kind)| Glue::load(&store, file, kind, self.features.descriptor_dim(), self.search.threads))
            .transpose()?;
        Ok(Box::new(LearnedIndex {
            method: self.clone(),
            network,
            matcher,
            template: pooled,
            turn_groups,
            gray: template.gray.try_clone()?,
            pyramid: VerificationPyramid::build(&template.gray)?,
            size: template.size(),
        }))
    }
}

/// The angle between two directions, degrees in [0, 180].
fn angle_apart_deg(a: f64, b: f64) -> f64 {
    let apart = (a - b).rem_euclid(360.0);
    apart.min(360.0 - apart)
}

/// The `top_k` keypoints of `image` turned by `degrees` ([`TurnedCanvas`]), and the map from
/// the turned image's pixels back to the image's.
fn detect_turned(
    network: &mut Extractor,
    image: &Mat,
    degrees: f64,
    top_k: usize,
) -> Result<(Keypoints, Similarity2), VisionError> {
    let canvas = TurnedCanvas::new(image, degrees)?;
    Ok((
        network.detect(&canvas.image, canvas.inside.as_ref(), top_k)?,
        canvas.image_t_canvas,
    ))
}

/// An image turned by an angle. A right angle moves the pixels exactly (OpenCV's `rotate`), so
/// the network sees the page as it would upright, up to its edges; any other angle turns it on
/// a canvas that holds all of it.
struct TurnedCanvas {
    image: Mat,
    /// Where a canvas shows the image, at least [`CANVAS_EDGE_PX`] from its edge (nonzero);
    /// `None` after a right angle: everywhere.
    inside: Option<Mat>,
    /// Maps the turned image's pixels to the image's.
    image_t_canvas: Similarity2,
}

impl TurnedCanvas {
    fn new(image: &Mat, degrees: f64) -> Result<Self, VisionError> {
        if let Some((turned, canvas_t_image)) = turned_by_right_angle(image, degrees)? {
            return Ok(Self {
                image: turned,
                inside: None,
                image_t_canvas: canvas_t_image.inverse(),
            });
        }
        let (canvas_t_image, size) = Similarity2::rotation_to_fit(degrees.to_radians(), image.cols(), image.rows());
        let covered = warp(&everywhere(image)?, &canvas_t_image, size, imgproc::INTER_NEAREST)?;
        Ok(Self {
            image: warp(image, &canvas_t_image, size, imgproc::INTER_LINEAR)?,
            inside: Some(morph(&covered, imgproc::MORPH_ERODE, CANVAS_EDGE_PX)?),
            image_t_canvas: canvas_t_image.inverse(),
        })
    }
}

/// Keypoints closer than this to the edge of an image turned on a larger canvas are dropped:
/// they describe the step to the canvas's black.
const CANVAS_EDGE_PX: i32 = 4;

/// An all-255 mask of `image`'s size.
fn everywhere(image: &Mat) -> Result<Mat, VisionError> {
    Ok(Mat::new_rows_cols_with_default(
        image.rows(),
        image.cols(),
        core::CV_8UC1,
        Scalar::all(255.0),
    )?)
}

/// A template indexed for a learned-feature method.
struct LearnedIndex {
    method: LearnedMethod,
    network: Extractor,
    /// The learned matcher, when the method refines with it.
    matcher: Option<Glue>,
    /// The template's keypoints at every size and turn, in full-size template pixels.
    template: Keypoints,
    /// The keypoints of each template turn (indices into `template`): each is matched on its
    /// own, so that the points of one turn do not take mutual matches from another's.
    turn_groups: Vec<Range<usize>>,
    /// The template's pixels, for the views LighterGlue sees.
    gray: Mat,
    pyramid: VerificationPyramid,
    size: (i32, i32),
}

impl TemplateIndex for LearnedIndex {
    fn template_size(&self) -> (i32, i32) {
        self.size
    }

    fn locate_checked(&mut self, fragment: &FragmentImage) -> Result<Option<Located>, VisionError> {
        let Self {
            method,
            network,
            matcher,
            template,
            turn_groups,
            gray,
            pyramid,
            ..
        } = self;
        let prepared = method.search.prepare(fragment)?;
        let mut search = PoseSearch::new(fragment, pyramid, method.search.good_enough);
        // The upright fragment and its keypoints from the turn search: LightGlue sees the same
        // view, so they are reused when it asks for as many keypoints.
        let mut upright: Option<(TurnedFragment, Keypoints)> = None;
        let mut match_turn =
            |degrees: f64, groups: &[Range<usize>], search: &mut PoseSearch| -> Result<bool, VisionError> {
                let turned = prepared.turned(degrees)?;
                let found = network.detect(&turned.image, Some(&turned.mask), method.fragment_top_k)?;
                let dim = method.features.descriptor_dim();
                let pairs = mutual_nearest(
                    &found.descriptors,
                    &template.descriptors,
                    dim,
                    groups,
                    method.min_similarity,
                );
                let done = search.consider_pair_groups(
                    &pairs,
                    |a| map_point(&turned.fragment_t_turned, found.points[a]),
                    |b| template.points[b],
                    &method.search.ransac,
                    method.search.max_hypotheses,
                )?;
                if degrees == 0.0 {
                    upright = Some((turned, found));
                }
                Ok(done)
            };
        let tried = search_turns(&method.turns_deg, &mut search, |degrees, search| {
            match_turn(degrees, turn_groups, search)
        })?;
        if let (Some(beyond_deg), Some(pose)) = (method.realign_beyond_deg, search.best_pose()) {
            let angle_deg = pose.angle_rad().to_degrees();
            if method.turn_offset_deg(angle_deg, &tried) > beyond_deg {
                // Turned by the pose's angle the fragment is upright: the upright template's
                // points are the ones to match.
                let upright = match method.template_turns_deg.iter().position(|&t| t == 0.0) {
                    Some(i) => &turn_groups[i..=i],
                    None => &turn_groups[..],
                };
                match_turn(angle_deg, upright, &mut search)?;
            }
        }
        if let (Some(refinement), Some(matcher), false) = (method.refinement, matcher.as_mut(), search.is_done()) {
            let (fragment_view, fragment_keypoints) = match upright.take() {
                Some(seen) if method.fragment_top_k == refinement.top_k => seen,
                _ => {
                    let view = prepared.turned(0.0)?;
                    let keypoints = network.detect(&view.image, Some(&view.mask), refinement.top_k)?;
                    (view, keypoints)
                }
            };
            let side_px = f64::from(fragment.gray.cols().max(fragment.gray.rows()));
            for template_t_fragment in search.leading_poses(refinement.hypotheses, 0.25 * side_px) {
                let view = TemplateView::around(gray, &template_t_fragment, &fragment_view, refinement.margin)?;
                let view_keypoints = network.detect(&view.image, Some(&view.mask), refinement.top_k)?;
                let pairs = matcher.match_sets(
                    &KeypointSet {
                        points: &fragment_keypoints.points,
                        scores: &fragment_keypoints.scores,
                        descriptors: &fragment_keypoints.descriptors,
                        image_size: (fragment_view.image.cols(), fragment_view.image.rows()),
                    },
                    &KeypointSet {
                        points: &view_keypoints.points,
                        scores: &view_keypoints.scores,
                        descriptors: &view_keypoints.descriptors,
                        image_size: (view.image.cols(), view.image.rows()),
                    },
                    refinement.min_probability,
                )?;
                if search.consider_pairs(
                    &pairs,
                    |a| map_point(&fragment_view.fragment_t_turned, fragment_keypoints.points[a]),
                    |b| map_point(&view.template_t_view, view_keypoints.points[b]),
                    &method.search.ransac,
                    method.search.max_hypotheses,
                )? {
                    break;
                }
            }
        }
        Ok(search.finish(method.search.min_verification))
    }
}

/// The template around a hypothesis, turned and scaled into the frame of the (prepared)
/// fragment, with a margin on every side.
struct TemplateView {
    image: Mat,
    /// Where the template has pixels (the view may reach past its edge).
    mask: Mat,
    template_t_view: Similarity2,
}

impl TemplateView {
    fn around(
        gray: &Mat,
        template_t_fragment: &Similarity2,
        fragment_view: &TurnedFragment,
        margin: f64,
    ) -> Result<Self, VisionError> {
        let (width, height) = (fragment_view.image.cols(), fragment_view.image.rows());
        let (pad_x, pad_y) = (margin * f64::from(width), margin * f64::from(height));
        let view_t_prepared = Similarity2::translation(pad_x, pad_y);
        let template_t_view = template_t_fragment
            .then_after(&fragment_view.fragment_t_turned)
            .then_after(&view_t_prepared.inverse());
        let size = (
            (f64::from(width) + 2.0 * pad_x).round() as i32,
            (f64::from(height) + 2.0 * pad_y).round() as i32,
        );
        let view_t_template = template_t_view.inverse();
        let image = warp(gray, &view_t_template, size, imgproc::INTER_LINEAR)?;
        let covered = warp(&everywhere(gray)?, &view_t_template, size, imgproc::INTER_NEAREST)?;
        Ok(Self {
            image,
            mask: morph(&covered, imgproc::MORPH_ERODE, CANVAS_EDGE_PX)?,
            template_t_view,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_apart_wrap_around_the_circle() {
        assert_eq!(angle_apart_deg(10.0, 350.0), 20.0);
        assert_eq!(angle_apart_deg(-170.0, 170.0), 20.0);
        assert_eq!(angle_apart_deg(90.0, -270.0), 0.0);
        assert_eq!(angle_apart_deg(0.0, 180.0), 180.0);
    }

    #[test]
    fn the_turn_offset_pairs_every_fragment_turn_tried_with_every_template_turn() {
        let xfeat = LearnedMethod::xfeat_mnn();
        // Upright fragment against the template at the right angles: 0, -90, -180, -270.
        assert_eq!(xfeat.turn_offset_deg(-88.0, &[0.0]), 2.0);
        assert_eq!(xfeat.turn_offset_deg(36.0, &[0.0]), 36.0);
        // The fragment at 45° as well: 45 − 0 is 9° from 36.
        assert_eq!(xfeat.turn_offset_deg(36.0, &[0.0, 45.0]), 9.0);
        let disk = LearnedMethod::disk_lightglue();
        assert_eq!(disk.turn_offset_deg(100.0, &disk.turns_deg), 10.0);
    }

    #[test]
    fn a_turned_image_maps_its_pixels_back_and_masks_a_canvas_corners() {
        let mut image = Mat::new_rows_cols_with_default(40, 60, core::CV_8UC1, Scalar::all(0.0)).expect("image");
        imgproc::circle(
            &mut image,
            opencv::core::Point::new(12, 7),
            2,
            Scalar::all(255.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .expect("dot");
        for degrees in [0.0, 90.0, 180.0, 270.0, 45.0, 30.0] {
            let canvas = TurnedCanvas::new(&image, degrees).expect("canvas");
            let dot = imgproc::moments(&canvas.image, false).expect("moments");
            let back = canvas
                .image_t_canvas
                .apply(nalgebra::Point2::new(dot.m10 / dot.m00, dot.m01 / dot.m00));
            assert!(
                (back.x - 12.0).abs() <= 0.5 && (back.y - 7.0).abs() <= 0.5,
                "{degrees}°: the dot maps back to ({:.1}, {:.1})",
                back.x,
                back.y
            );
            let (width, height) = (canvas.image.cols(), canvas.image.rows());
            match &canvas.inside {
                None => {
                    assert_eq!(degrees % 90.0, 0.0, "{degrees}°: only right angles need no mask");
                    let (canvas_t_image, _) = Similarity2::rotation_to_fit(f64::to_radians(degrees), 60, 40);
                    let turned_by = canvas.image_t_canvas.inverse().angle_rad();
                    assert!(
                        angle_apart_deg(turned_by.to_degrees(), canvas_t_image.angle_rad().to_degrees()) < 1e-9,
                        "{degrees}°: turned the way rotation_to_fit turns"
                    );
                    let (w, h) = if degrees % 180.0 == 0.0 { (60, 40) } else { (40, 60) };
                    assert_eq!((width, height), (w, h), "{degrees}°: a right angle keeps every pixel");
                }
                Some(inside) => {
                    let inside = |x: i32, y: i32| *inside.at_2d::<u8>(y, x).expect("pixel") != 0;
                    assert!(inside(width / 2, height / 2), "{degrees}°: the centre is inside");
                    assert!(
                        !inside(1, 1) && !inside(width - 2, height - 2),
                        "{degrees}°: the corners are not"
                    );
                }
            }
        }
    }
}
