//! `xfeat-mnn`: XFeat keypoints and descriptors ([`crate::learned::xfeat`]) matched by mutual
//! nearest neighbour, a RANSAC similarity fit, and pixel verification of each hypothesis.
//!
//! XFeat is neither rotation- nor scale-invariant, so both are searched: the template's
//! features are computed once at full, half and quarter size and pooled (points mapped back to
//! full-size template pixels), which covers fragments down to a quarter of the template's
//! scale; the fragment is tried turned by 0, 90, 180 and 270 degrees, then by the diagonals
//! (XFeat tolerates about 20 degrees), enlarged first when it is small, and the best-verified
//! pose wins. A pose that verifies well enough ends the search early.

use crate::cache::FeatureCache;
use crate::features::resize_by;
use crate::learned::mutual_nn::mutual_nearest;
use crate::learned::xfeat::{Keypoints, XFeat, DESCRIPTOR_DIM, MODEL_FILE};
use crate::matcher::{Matcher, TemplateIndex};
use crate::morphology::morph;
use crate::onnx::ModelStore;
use crate::pose_fit::{fit_hypotheses, RansacParams};
use crate::verify::VerificationPyramid;
use crate::{FragmentImage, Template, VisionError};
use folio_core::{Located, Similarity2};
use nalgebra::Point2;
use opencv::core::{self, Mat, Point2f, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;
use serde::Serialize;

/// Settings of `xfeat-mnn`.
#[derive(Debug, Clone, Serialize)]
pub struct XFeatMnn {
    /// Keypoints kept from the full-size template; the smaller sizes keep proportionally fewer.
    pub template_top_k: usize,
    /// Keypoints kept from a fragment.
    pub fragment_top_k: usize,
    /// Template sizes whose features are pooled.
    pub template_scales: Vec<f64>,
    /// Fragments whose side (square root of the area) is smaller are enlarged to it, at most
    /// 4×.
    pub min_fragment_side_px: f64,
    /// Keypoints closer than this to the torn edge are dropped (they describe the cut).
    pub edge_margin_px: i32,
    /// Least cosine similarity of a mutual nearest neighbour pair.
    pub min_similarity: f32,
    /// Fit of fragment pixels to template pixels.
    pub ransac: RansacParams,
    /// Turns of the fragment tried, in order, degrees; the search stops at the first that
    /// verifies well enough. The right angles come first; the diagonals catch fragments turned
    /// too far from all four for XFeat.
    pub turns_deg: Vec<f64>,
    /// Hypotheses per turn of the fragment.
    pub max_hypotheses: usize,
    /// A pose verified at least this well ends the search.
    pub good_enough: f64,
    /// The best pose is returned only if it verifies at least this well.
    pub min_verification: f64,
    /// CPU threads for the network.
    pub threads: usize,
}

impl Default for XFeatMnn {
    fn default() -> Self {
        Self {
            template_top_k: 4096,
            fragment_top_k: 1024,
            template_scales: vec![1.0, 0.5, 0.25],
            min_fragment_side_px: 160.0,
            edge_margin_px: 3,
            min_similarity: 0.5,
            ransac: RansacParams {
                threshold_px: 6.0,
                ..RansacParams::default()
            },
            turns_deg: vec![0.0, 90.0, 180.0, 270.0, 45.0, 135.0, 225.0, 315.0],
            max_hypotheses: 2,
            good_enough: 0.3,
            min_verification: 0.08,
            threads: 2,
        }
    }
}

impl Matcher for XFeatMnn {
    fn name(&self) -> &'static str {
        "xfeat-mnn"
    }

    fn summary(&self) -> &'static str {
        "XFeat (ONNX) + mutual nearest neighbour + RANSAC similarity, template at 3 sizes, fragment at up to 8 turns, verified"
    }

    fn settings(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    fn missing(&self) -> Option<String> {
        crate::onnx::runtime::installed_runtime_library().err().or_else(|| {
            ModelStore::in_user_cache_dir()
                .model_path(MODEL_FILE)
                .err()
                .map(|e| e.to_string())
        })
    }

    fn index_template(
        &self,
        template: &Template,
        _cache: &FeatureCache,
    ) -> Result<Box<dyn TemplateIndex>, VisionError> {
        let mut network = XFeat::load(&ModelStore::in_user_cache_dir(), self.threads)?;
        let mut pooled = Keypoints::default();
        for &scale in &self.template_scales {
            let resized = resize_by(&template.gray, scale)?;
            let size = (resized.cols(), resized.rows());
            let top_k = ((self.template_top_k as f64) * scale).round().max(1.0) as usize;
            let found = network.detect(&resized, None, top_k)?;
            let back = Similarity2::resize_map(size, template.size());
            pooled.points.extend(found.points.iter().map(|p| map_point(&back, *p)));
            pooled.scores.extend(found.scores);
            pooled.descriptors.extend(found.descriptors);
        }
        if pooled.points.len() < self.ransac.min_inliers {
            return Err(VisionError::TemplateWithoutFeatures {
                name: template.name.clone(),
            });
        }
        Ok(Box::new(XFeatIndex {
            method: self.clone(),
            network,
            template: pooled,
            pyramid: VerificationPyramid::build(&template.gray)?,
            size: template.size(),
        }))
    }
}

fn map_point(pose: &Similarity2, p: Point2f) -> Point2f {
    let q = pose.apply(Point2::new(f64::from(p.x), f64::from(p.y)));
    Point2f::new(q.x as f32, q.y as f32)
}

/// A template indexed for `xfeat-mnn`.
struct XFeatIndex {
    method: XFeatMnn,
    network: XFeat,
    template: Keypoints,
    pyramid: VerificationPyramid,
    size: (i32, i32),
}

impl TemplateIndex for XFeatIndex {
    fn template_size(&self) -> (i32, i32) {
        self.size
    }

    fn locate_checked(&mut self, fragment: &FragmentImage) -> Result<Option<Located>, VisionError> {
        let filled = fragment.filled_background()?;
        let inner = morph(&fragment.mask, imgproc::MORPH_ERODE, self.method.edge_margin_px)?;
        let side_px = f64::from(fragment.area_px()?).sqrt();
        let enlarge = (self.method.min_fragment_side_px / side_px.max(1.0)).clamp(1.0, 4.0);
        let (image, mask) = if enlarge > 1.0 {
            let mut mask = Mat::default();
            imgproc::resize(
                &inner,
                &mut mask,
                Size::new(0, 0),
                enlarge,
                enlarge,
                imgproc::INTER_NEAREST,
            )?;
            (resize_by(&filled, enlarge)?, mask)
        } else {
            (filled, inner)
        };
        let enlarged_t_fragment = Similarity2::resize_map(
            (fragment.gray.cols(), fragment.gray.rows()),
            (image.cols(), image.rows()),
        );
        let mut best: Option<Located> = None;
        for &degrees in &self.method.turns_deg {
            let angle = degrees.to_radians();
            let (turned_t_enlarged, (w, h)) = Similarity2::rotation_to_fit(angle, image.cols(), image.rows());
            let turned_image = warp(&image, &turned_t_enlarged, (w, h), imgproc::INTER_LINEAR)?;
            let turned_mask = warp(&mask, &turned_t_enlarged, (w, h), imgproc::INTER_NEAREST)?;
            let found = self
                .network
                .detect(&turned_image, Some(&turned_mask), self.method.fragment_top_k)?;
            let pairs = mutual_nearest(
                &found.descriptors,
                &self.template.descriptors,
                DESCRIPTOR_DIM,
                self.method.min_similarity,
            );
            let fragment_t_turned = turned_t_enlarged.then_after(&enlarged_t_fragment).inverse();
            let src: Vec<Point2f> = pairs
                .iter()
                .map(|p| map_point(&fragment_t_turned, found.points[p.a]))
                .collect();
            let dst: Vec<Point2f> = pairs.iter().map(|p| self.template.points[p.b]).collect();
            let pyramid = &self.pyramid;
            let method = &self.method;
            fit_hypotheses(&src, &dst, &method.ransac, method.max_hypotheses, |fit| {
                let verification = pyramid.score(&fragment.gray, &fragment.mask, &fit.pose)?;
                let candidate = Located {
                    pose: fit.pose,
                    inliers: fit.inlier_count(),
                    verification: Some(verification),
                };
                if best
                    .as_ref()
                    .is_none_or(|b| b.verification.unwrap_or(-1.0) < verification)
                {
                    best = Some(candidate);
                }
                Ok(verification >= method.good_enough)
            })?;
            if best
                .as_ref()
                .is_some_and(|b| b.verification.unwrap_or(-1.0) >= self.method.good_enough)
            {
                break;
            }
        }
        Ok(best.filter(|b| b.verification.unwrap_or(-1.0) >= self.method.min_verification))
    }
}

/// `image` mapped through `new_t_old` onto a `size` canvas.
fn warp(image: &Mat, new_t_old: &Similarity2, size: (i32, i32), interpolation: i32) -> Result<Mat, VisionError> {
    let rows = new_t_old.to_rows();
    let affine = Mat::from_slice_2d(&[rows[0], rows[1]])?;
    let mut out = Mat::default();
    imgproc::warp_affine(
        image,
        &mut out,
        &affine,
        Size::new(size.0, size.1),
        interpolation,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    Ok(out)
}
