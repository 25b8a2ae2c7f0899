//! Folio's own SIFT pipeline, built to survive damage, small fragments and repetitive text:
//!
//! - RootSIFT descriptors, template features from a small resolution pyramid (cached);
//! - mask-aware extraction: the fragment's background is filled with its mean gray and no
//!   keypoint within a margin of the torn edge is kept, so the edge itself matches nothing;
//! - small fragments are upsampled before extraction;
//! - several pose hypotheses (sequential RANSAC on ratio-test matches, then on all k nearest
//!   neighbours), each verified by correlating the fragment's pixels with the template region
//!   ([`crate::verify`]); the best-verified pose wins.
//!
//! A method runs one or more *stages* (fragment-side settings), cheapest first, and stops at
//! the first stage whose pose verifies: that is the `cascade`. Fragments too small for
//! features that no stage verified get a dense correlation search ([`crate::dense`]).

use crate::cache::FeatureCache;
use crate::dense::{DenseSearchParams, ScaleLadder};
use crate::matcher::{Matcher, StageRun, TemplateIndex};
use crate::morphology::morph;
use crate::pose_fit::{fit_hypotheses, RansacParams};
use crate::resize::{resize_by, resize_with_mask};
use crate::sift::features::{extract_sift, Features, SiftParams};
use crate::sift::neighbours::{all_neighbours, ratio_test, Correspondence, DescriptorIndex, NeighbourSearch};
use crate::verify::VerificationPyramid;
use crate::{FragmentImage, Template, VisionError};
use folio_core::Located;
use opencv::core::{self, Mat, Point2f};
use opencv::imgproc;
use opencv::prelude::*;
use serde::Serialize;
use std::time::Instant;

/// How the template's features are computed and searched.
#[derive(Debug, Clone, Serialize)]
pub struct TemplateSide {
    /// SIFT settings on the template.
    pub sift: SiftParams,
    /// Template resolutions whose features are pooled (1 = full size, 0.5 = half, ...).
    pub levels: Vec<f64>,
    /// Neighbour search in the pooled descriptors.
    pub search: NeighbourSearch,
}

/// Fragment-side settings of one stage.
#[derive(Debug, Clone, Serialize)]
pub struct Stage {
    /// What reports call the stage (`fast`, `thorough`).
    #[serde(skip)]
    pub name: &'static str,
    /// SIFT settings on the fragment.
    pub sift: SiftParams,
    /// Fragments whose square root of area is below this many pixels are enlarged towards it
    /// before extraction; 0 never enlarges.
    pub upsample_below_px: f64,
    /// Largest enlargement factor.
    pub max_upsample: f64,
    /// Fragments whose square root of area is above this many pixels are shrunk to it before
    /// extraction (SIFT doubles the image first, so the cost falls with the square); 0 never
    /// shrinks.
    pub shrink_above_px: f64,
    /// Keypoints closer than this to the mask's edge (fragment pixels) are dropped.
    pub edge_margin_px: f64,
    /// Lowe's ratio for the first round of matches.
    pub ratio: f32,
    /// When above 0, a second round uses each feature's this many nearest neighbours.
    pub candidates_per_feature: usize,
    /// Most hypotheses drawn per round.
    pub hypotheses: usize,
    /// RANSAC of template points onto fragment points; the threshold is in fragment pixels.
    pub ransac: RansacParams,
}

/// A staged, verified SIFT method (see the module documentation).
#[derive(Debug, Clone, Serialize)]
pub struct RobustSift {
    #[serde(skip)]
    name: &'static str,
    #[serde(skip)]
    summary: &'static str,
    /// Template features.
    pub template: TemplateSide,
    /// Stages, tried in order.
    pub stages: Vec<Stage>,
    /// A pose whose verification score reaches this is accepted and ends the search.
    pub accept_score: f64,
    /// Poses below this score are not reported at all.
    pub min_score: f64,
    /// Poses whose scale (template px per fragment px) lies outside this range are discarded.
    pub scale_range: (f64, f64),
    /// Dense search for small fragments that no stage verified; `None` skips it.
    pub dense: Option<DenseSearchParams>,
}

/// A fragment's gray image may differ from the template in scale by at most this much.
const SCALE_RANGE: (f64, f64) = (0.125, 40.0);

impl RobustSift {
    fn template_side() -> TemplateSide {
        TemplateSide {
            sift: SiftParams {
                contrast_threshold: 0.03,
                root_sift: true,
                ..SiftParams::default()
            },
            levels: vec![1.0, 0.5],
            search: NeighbourSearch::Flann { trees: 4, checks: 32 },
        }
    }

    fn fast_stage() -> Stage {
        Stage {
            name: "fast",
            sift: SiftParams {
                contrast_threshold: 0.03,
                root_sift: true,
                ..SiftParams::default()
            },
            upsample_below_px: 0.0,
            max_upsample: 1.0,
            shrink_above_px: 192.0,
            edge_margin_px: 3.0,
            ratio: 0.8,
            candidates_per_feature: 0,
            hypotheses: 2,
            ransac: RansacParams {
                threshold_px: 1.5,
                max_iterations: 2000,
                ..RansacParams::default()
            },
        }
    }

    fn thorough_stage() -> Stage {
        Stage {
            name: "thorough",
            sift: SiftParams {
                contrast_threshold: 0.015,
                root_sift: true,
                ..SiftParams::default()
            },
            upsample_below_px: 256.0,
            max_upsample: 4.0,
            shrink_above_px: 0.0,
            edge_margin_px: 2.0,
            ratio: 0.9,
            candidates_per_feature: 3,
            hypotheses: 4,
            ransac: RansacParams {
                threshold_px: 1.5,
                max_iterations: 10_000,
                ..RansacParams::default()
            },
        }
    }

    fn with_stages(
        name: &'static str,
        summary: &'static str,
        stages: Vec<Stage>,
        dense: Option<DenseSearchParams>,
    ) -> Self {
        Self {
            name,
            summary,
            template: Self::template_side(),
            stages,
            accept_score: 0.3,
            min_score: 0.08,
            scale_range: SCALE_RANGE,
            dense,
        }
    }

    /// One cheap stage: ratio-test matches only, no enlargement (`robust-sift-fast`).
    pub fn fast() -> Self {
        Self::with_stages(
            "robust-sift-fast",
            "verified RootSIFT, one cheap stage",
            vec![Self::fast_stage()],
            None,
        )
    }

    /// One thorough stage: enlargement, k-neighbour candidates, more hypotheses (`robust-sift`).
    pub fn thorough() -> Self {
        Self::with_stages(
            "robust-sift",
            "verified RootSIFT with enlargement of small fragments and k-neighbour hypotheses, dense search for tiny ones",
            vec![Self::thorough_stage()],
            Some(DenseSearchParams::default()),
        )
    }

    /// The cheap stage, then the thorough one for fragments it cannot verify (`cascade`).
    pub fn cascade() -> Self {
        Self::with_stages(
            "cascade",
            "robust-sift-fast, then robust-sift (and dense search) for fragments whose pose does not verify",
            vec![Self::fast_stage(), Self::thorough_stage()],
            Some(DenseSearchParams::default()),
        )
    }
}

impl Matcher for RobustSift {
    fn name(&self) -> &'static str {
        self.name
    }

    fn summary(&self) -> &'static str {
        self.summary
    }

    fn settings(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    fn index_template(&self, template: &Template, cache: &FeatureCache) -> Result<Box<dyn TemplateIndex>, VisionError> {
        let settings = serde_json::to_string(&self.template).unwrap_or_default();
        let features = cache.features(template, &format!("robust-sift\n{settings}"), || {
            pyramid_features(&template.gray, &self.template)
        })?;
        if features.is_empty() {
            return Err(VisionError::TemplateWithoutFeatures {
                name: template.name.clone(),
            });
        }
        Ok(Box::new(RobustSiftIndex {
            method: self.clone(),
            size: template.size(),
            index: DescriptorIndex::build(&features.descriptors, self.template.search)?,
            features,
            pyramid: VerificationPyramid::build(&template.gray)?,
            ladder: self
                .dense
                .as_ref()
                .map(|params| ScaleLadder::build(&template.gray, params))
                .transpose()?,
            stages_run: Vec::new(),
        }))
    }
}

/// SIFT features of the template at each pyramid level, in full-resolution coordinates.
fn pyramid_features(gray: &Mat, side: &TemplateSide) -> Result<Features, VisionError> {
    let mut parts = Vec::new();
    for &level in &side.levels {
        let image = if (level - 1.0).abs() < 1e-9 {
            gray.try_clone()?
        } else {
            resize_by(gray, level)?
        };
        parts.push(extract_sift(&image, &Mat::default(), &side.sift)?.rescaled((1.0 / level) as f32));
    }
    Features::concatenate(parts)
}

struct RobustSiftIndex {
    method: RobustSift,
    size: (i32, i32),
    features: Features,
    index: DescriptorIndex,
    pyramid: VerificationPyramid,
    ladder: Option<ScaleLadder>,
    /// The stages the last locate ran.
    stages_run: Vec<StageRun>,
}

impl TemplateIndex for RobustSiftIndex {
    fn template_size(&self) -> (i32, i32) {
        self.size
    }

    fn locate_checked(&mut self, fragment: &FragmentImage) -> Result<Option<Located>, VisionError> {
        self.stages_run.clear();
        let verify_mask = morph(&fragment.mask, imgproc::MORPH_ERODE, 2)?;
        let accept = self.method.accept_score;
        let mut best: Option<Located> = None;
        for stage in self.method.stages.clone() {
            let started = Instant::now();
            keep_better(&mut best, self.run_stage(&stage, fragment, &verify_mask)?);
            let answered = best.as_ref().is_some_and(|b| score(b) >= accept);
            self.record_stage(stage.name, started, answered);
            if answered {
                break;
            }
        }
        if best.as_ref().is_none_or(|b| score(b) < accept) && self.dense_applies(fragment)? {
            let started = Instant::now();
            let hit = self.dense_search(fragment, &verify_mask)?;
            let answered = hit.as_ref().is_some_and(|h| score(h) >= self.method.min_score);
            self.record_stage("dense", started, answered);
            keep_better(&mut best, hit);
        }
        Ok(best.filter(|b| score(b) >= self.method.min_score))
    }

    fn last_stages(&self) -> Vec<StageRun> {
        self.stages_run.clone()
    }
}

fn score(located: &Located) -> f64 {
    located.verification.unwrap_or(-1.0)
}

/// Replaces `best` by `candidate` when the candidate verifies better.
fn keep_better(best: &mut Option<Located>, candidate: Option<Located>) {
    if let Some(candidate) = candidate {
        if best.as_ref().is_none_or(|b| score(&candidate) > score(b)) {
            *best = Some(candidate);
        }
    }
}

impl RobustSiftIndex {
    fn record_stage(&mut self, stage: &str, started: Instant, answered: bool) {
        self.stages_run.push(StageRun {
            stage: stage.to_string(),
            ms: started.elapsed().as_secs_f64() * 1000.0,
            answered,
        });
    }

    /// Whether the method has a dense search and the fragment is small enough for it.
    fn dense_applies(&self, fragment: &FragmentImage) -> Result<bool, VisionError> {
        let (Some(params), Some(_)) = (&self.method.dense, &self.ladder) else {
            return Ok(false);
        };
        Ok(f64::from(fragment.area_px()?).sqrt() < params.max_fragment_side_px)
    }

    /// Dense search (see [`Self::dense_applies`]); the hit is verified like any other
    /// hypothesis and has no feature inliers.
    fn dense_search(&self, fragment: &FragmentImage, verify_mask: &Mat) -> Result<Option<Located>, VisionError> {
        let (Some(params), Some(ladder)) = (&self.method.dense, &self.ladder) else {
            return Ok(None);
        };
        let Some(hit) = ladder.search(fragment, params)? else {
            return Ok(None);
        };
        let verification = self.pyramid.score(&fragment.gray, verify_mask, &hit.pose)?;
        tracing::debug!(fragment = %fragment.name, peak = hit.peak, runner_up = hit.runner_up, verification, "dense hit");
        Ok(Some(Located {
            pose: hit.pose,
            inliers: 0,
            verification: Some(verification),
        }))
    }

    /// The best-verified pose of one stage.
    fn run_stage(
        &mut self,
        stage: &Stage,
        fragment: &FragmentImage,
        verify_mask: &Mat,
    ) -> Result<Option<Located>, VisionError> {
        let query = fragment_features(fragment, stage)?;
        if query.len() < stage.ransac.min_inliers {
            return Ok(None);
        }
        let neighbours = self
            .index
            .knn(&query.descriptors, stage.candidates_per_feature.max(2))?;
        let mut rounds = vec![ratio_test(&neighbours, stage.ratio)];
        if stage.candidates_per_feature > 0 {
            rounds.push(all_neighbours(&neighbours));
        }
        let mut best: Option<Located> = None;
        for matches in rounds {
            for candidate in self.verified_hypotheses(&query, &matches, stage, fragment, verify_mask)? {
                keep_better(&mut best, Some(candidate));
            }
            if best.as_ref().is_some_and(|b| score(b) >= self.method.accept_score) {
                break;
            }
        }
        Ok(best)
    }

    fn verified_hypotheses(
        &self,
        query: &Features,
        matches: &[Correspondence],
        stage: &Stage,
        fragment: &FragmentImage,
        verify_mask: &Mat,
    ) -> Result<Vec<Located>, VisionError> {
        let template_points: Vec<Point2f> = matches
            .iter()
            .map(|m| Point2f::new(self.features.keypoints[m.train].x, self.features.keypoints[m.train].y))
            .collect();
        let fragment_points: Vec<Point2f> = matches
            .iter()
            .map(|m| Point2f::new(query.keypoints[m.query].x, query.keypoints[m.query].y))
            .collect();
        // Fit template → fragment so that the threshold is in fragment pixels, where the
        // keypoint noise of a small fragment lives; then invert.
        let (low, high) = self.method.scale_range;
        let accept = self.method.accept_score;
        let mut verified = Vec::new();
        fit_hypotheses(
            &template_points,
            &fragment_points,
            &stage.ransac,
            stage.hypotheses,
            |fit| {
                let pose = fit.pose.inverse();
                if !(low..=high).contains(&pose.scale()) {
                    return Ok(false);
                }
                let verification = self.pyramid.score(&fragment.gray, verify_mask, &pose)?;
                tracing::debug!(
                    fragment = %fragment.name,
                    matches = matches.len(),
                    inliers = fit.inlier_count(),
                    scale = pose.scale(),
                    rotation_deg = pose.rotation_deg(),
                    verification,
                    "pose hypothesis"
                );
                verified.push(Located {
                    pose,
                    inliers: fit.inlier_count(),
                    verification: Some(verification),
                });
                Ok(verification >= accept)
            },
        )?;
        Ok(verified)
    }
}

/// SIFT features of the fragment for one stage, in fragment pixels: background filled with the
/// fragment's mean gray, enlarged when small, keypoints near the torn edge dropped.
fn fragment_features(fragment: &FragmentImage, stage: &Stage) -> Result<Features, VisionError> {
    let filled = fragment.filled_background()?;

    let side = f64::from(fragment.area_px()?).sqrt();
    let factor = if stage.upsample_below_px > 0.0 && side < stage.upsample_below_px {
        (stage.upsample_below_px / side).min(stage.max_upsample)
    } else if stage.shrink_above_px > 0.0 && side > stage.shrink_above_px {
        stage.shrink_above_px / side
    } else {
        1.0
    };
    let (image, mask) = resize_with_mask(filled, &fragment.mask, factor)?;
    let mut distance = Mat::default();
    imgproc::distance_transform(&mask, &mut distance, imgproc::DIST_L2, 3, core::CV_32F)?;
    let features = extract_sift(&image, &mask, &stage.sift)?;
    let margin = (stage.edge_margin_px * factor) as f32;
    let mut kept = Vec::new();
    for (row, keypoint) in features.keypoints.iter().enumerate() {
        let x = (keypoint.x.round() as i32).clamp(0, distance.cols() - 1);
        let y = (keypoint.y.round() as i32).clamp(0, distance.rows() - 1);
        if *distance.at_2d::<f32>(y, x)? >= margin {
            kept.push(row);
        }
    }
    Ok(select(&features, &kept)?.rescaled((1.0 / factor) as f32))
}

/// The features at the given rows.
fn select(features: &Features, rows: &[usize]) -> Result<Features, VisionError> {
    if rows.is_empty() {
        return Ok(Features {
            keypoints: Vec::new(),
            descriptors: Mat::default(),
        });
    }
    let columns = features.descriptors.cols() as usize;
    let all = features.descriptors.data_typed::<f32>()?;
    let mut values = Vec::with_capacity(rows.len() * columns);
    for &row in rows {
        values.extend_from_slice(&all[row * columns..(row + 1) * columns]);
    }
    let descriptors = Mat::new_rows_cols_with_data(rows.len() as i32, columns as i32, &values)?.try_clone()?;
    Ok(Features {
        keypoints: rows.iter().map(|&r| features.keypoints[r]).collect(),
        descriptors,
    })
}
