//! What the learned methods share, as none of their networks is rotation-invariant: the
//! fragment is prepared once (torn edge eroded, resized to the working scale or enlarged when
//! small), then shown to the network turned by one angle after another; each turn's
//! correspondences are fitted and every hypothesis verified against the template's pixels, the
//! best-verified pose winning and a good enough one ending the search.

use crate::learned::mutual_nn::Pair;
use crate::morphology::morph;
use crate::pose_fit::{fit_hypotheses, RansacParams};
use crate::resize::resize_with_mask;
use crate::verify::VerificationPyramid;
use crate::{FragmentImage, VisionError};
use folio_core::{Located, Similarity2};
use nalgebra::Point2;
use opencv::core::{self, Mat, Point2f, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, PI};

/// The longest side, pixels, of an image a feature network sees, template or fragment: larger
/// ones are shrunk to it. The networks' memory grows with the pixels (ALIKED takes about 4 GB
/// at this size, see BENCHMARKS.md), and the benchmark's pages are this size.
pub const MAX_NETWORK_SIDE_PX: f64 = 1600.0;

/// What a turned search needs, whichever network matches: how the fragment is prepared, how
/// poses are fitted to the matches, and when one is good enough.
#[derive(Debug, Clone, Serialize)]
pub struct SearchSettings {
    /// Fragments are resized by this factor before the network sees them, or enlarged to
    /// `min_fragment_side_px`; the template sizes should be as much smaller.
    pub working_scale: f64,
    /// Fragments whose side (square root of the area) is smaller are enlarged to it, at most
    /// 4×.
    pub min_fragment_side_px: f64,
    /// Fragments whose longer side is larger are shrunk to it (and never past
    /// [`MAX_NETWORK_SIDE_PX`]): a network's time grows with the pixels it sees, and a large
    /// fragment has detail to spare.
    pub max_fragment_side_px: f64,
    /// Matches closer than this to the torn edge are dropped (they describe the cut).
    pub edge_margin_px: i32,
    /// Fit of fragment pixels to template pixels.
    pub ransac: RansacParams,
    /// Hypotheses fitted to each set of matches.
    pub max_hypotheses: usize,
    /// A pose verified at least this well ends the search.
    pub good_enough: f64,
    /// The best pose is returned only if it verifies at least this well.
    pub min_verification: f64,
    /// CPU threads for the networks.
    pub threads: usize,
}

impl Default for SearchSettings {
    /// What the learned methods start from (`xfeat-mnn`'s settings): the fragment at full size
    /// (shrunk only past [`MAX_NETWORK_SIDE_PX`]), enlarged to a side of 160 px, 3 px of torn
    /// edge dropped; 2 similarities fitted to each set of matches with a 6 px RANSAC threshold;
    /// a pose verified at 0.3 ends the search and one below 0.08 is not returned; 2 threads.
    fn default() -> Self {
        Self {
            working_scale: 1.0,
            min_fragment_side_px: 160.0,
            max_fragment_side_px: MAX_NETWORK_SIDE_PX,
            edge_margin_px: 3,
            ransac: RansacParams {
                threshold_px: 6.0,
                ..RansacParams::default()
            },
            max_hypotheses: 2,
            good_enough: 0.3,
            min_verification: 0.08,
            threads: 2,
        }
    }
}

impl SearchSettings {
    /// `fragment` prepared for these settings ([`PreparedFragment::new`]).
    pub(crate) fn prepare(&self, fragment: &FragmentImage) -> Result<PreparedFragment, VisionError> {
        PreparedFragment::new(
            fragment,
            self.edge_margin_px,
            self.min_fragment_side_px,
            self.max_fragment_side_px,
            self.working_scale,
        )
    }
}

/// A fragment ready to be turned: background filled, mask eroded away from the torn edge, both
/// resized to the network's working scale, or enlarged when the fragment is small.
pub(crate) struct PreparedFragment {
    image: Mat,
    mask: Mat,
    enlarged_t_fragment: Similarity2,
}

/// The fragment turned by one angle: the network's input.
pub(crate) struct TurnedFragment {
    /// 8-bit gray image.
    pub image: Mat,
    /// Where keypoints may lie (nonzero).
    pub mask: Mat,
    /// Maps the turned image's pixels back to the original fragment's.
    pub fragment_t_turned: Similarity2,
}

impl PreparedFragment {
    /// Erodes the mask by `edge_margin_px` and resizes the fragment by `working_scale`, or
    /// more, up to 4×, so that its side (square root of its area) is at least `min_side_px`;
    /// never so that its longer side passes `max_longer_px` or [`MAX_NETWORK_SIDE_PX`].
    pub fn new(
        fragment: &FragmentImage,
        edge_margin_px: i32,
        min_side_px: f64,
        max_longer_px: f64,
        working_scale: f64,
    ) -> Result<Self, VisionError> {
        let filled = fragment.filled_background()?;
        let inner = morph(&fragment.mask, imgproc::MORPH_ERODE, edge_margin_px)?;
        let side_px = f64::from(fragment.area_px()?).sqrt();
        let longer_px = f64::from(fragment.gray.cols().max(fragment.gray.rows()));
        let enlarge = (min_side_px / side_px.max(1.0))
            .clamp(working_scale.min(4.0), 4.0)
            .min(max_longer_px.min(MAX_NETWORK_SIDE_PX) / longer_px);
        let (image, mask) = resize_with_mask(filled, &inner, enlarge)?;
        let enlarged_t_fragment = Similarity2::resize_map(
            (fragment.gray.cols(), fragment.gray.rows()),
            (image.cols(), image.rows()),
        );
        Ok(Self {
            image,
            mask,
            enlarged_t_fragment,
        })
    }

    /// The fragment turned by `degrees` on a canvas that holds all of it.
    pub fn turned(&self, degrees: f64) -> Result<TurnedFragment, VisionError> {
        let (turned_t_enlarged, size) =
            Similarity2::rotation_to_fit(degrees.to_radians(), self.image.cols(), self.image.rows());
        Ok(TurnedFragment {
            image: warp(&self.image, &turned_t_enlarged, size, imgproc::INTER_LINEAR)?,
            mask: warp(&self.mask, &turned_t_enlarged, size, imgproc::INTER_NEAREST)?,
            fragment_t_turned: turned_t_enlarged.then_after(&self.enlarged_t_fragment).inverse(),
        })
    }

    /// [`PreparedFragment::turned`], except that a right angle moves the pixels exactly
    /// ([`turned_by_right_angle`]), on a canvas of the fragment's own size.
    pub fn turned_exactly(&self, degrees: f64) -> Result<TurnedFragment, VisionError> {
        match (
            turned_by_right_angle(&self.image, degrees)?,
            turned_by_right_angle(&self.mask, degrees)?,
        ) {
            (Some((image, turned_t_enlarged)), Some((mask, _))) => Ok(TurnedFragment {
                image,
                mask,
                fragment_t_turned: turned_t_enlarged.then_after(&self.enlarged_t_fragment).inverse(),
            }),
            _ => self.turned(degrees),
        }
    }
}

/// `image` turned by `degrees` when that is a right angle (0, 90, 180 or 270 up to whole
/// turns), moving the pixels exactly (OpenCV's `rotate`), with the map from the image's pixels
/// to the turned one's; `None` for any other angle. The turn is the one of
/// `Similarity2::rotation_to_fit`, which moves (x, y) to (−y, x) at 90°.
pub(crate) fn turned_by_right_angle(image: &Mat, degrees: f64) -> Result<Option<(Mat, Similarity2)>, VisionError> {
    let (last_x, last_y) = (f64::from(image.cols() - 1), f64::from(image.rows() - 1));
    let (code, turned_t_image) = match degrees.rem_euclid(360.0) {
        0.0 => return Ok(Some((image.try_clone()?, Similarity2::identity()))),
        90.0 => (core::ROTATE_90_CLOCKWISE, Similarity2::new(1.0, FRAC_PI_2, last_y, 0.0)),
        180.0 => (core::ROTATE_180, Similarity2::new(1.0, PI, last_x, last_y)),
        270.0 => (
            core::ROTATE_90_COUNTERCLOCKWISE,
            Similarity2::new(1.0, -FRAC_PI_2, 0.0, last_x),
        ),
        _ => return Ok(None),
    };
    let mut turned = Mat::default();
    core::rotate(image, &mut turned, code)?;
    Ok(Some((turned, turned_t_image)))
}

/// The best-verified pose so far of one fragment, and every pose verified on the way.
pub(crate) struct PoseSearch<'a> {
    fragment: &'a FragmentImage,
    pyramid: &'a VerificationPyramid,
    good_enough: f64,
    best: Option<Located>,
    verified: Vec<Located>,
}

impl<'a> PoseSearch<'a> {
    /// A search for `fragment` in the template `pyramid` verifies; a pose verified at least
    /// `good_enough` ends it.
    pub fn new(fragment: &'a FragmentImage, pyramid: &'a VerificationPyramid, good_enough: f64) -> Self {
        Self {
            fragment,
            pyramid,
            good_enough,
            best: None,
            verified: Vec::new(),
        }
    }

    /// Fits up to `max_hypotheses` poses to the matched `pairs` and verifies each; a pair's
    /// first point is placed in fragment pixels by `fragment_point`, its second in template
    /// pixels by `template_point`. Returns whether the search is done.
    pub fn consider_pairs(
        &mut self,
        pairs: &[Pair],
        fragment_point: impl Fn(usize) -> Point2f,
        template_point: impl Fn(usize) -> Point2f,
        ransac: &RansacParams,
        max_hypotheses: usize,
    ) -> Result<bool, VisionError> {
        let (src, dst) = placed(pairs, &fragment_point, &template_point);
        self.consider_points(&src, &dst, ransac, max_hypotheses)
    }

    /// [`PoseSearch::consider_pairs`] for correspondences already placed: fragment pixels `src`,
    /// template pixels `dst`, one pair per index.
    pub fn consider_points(
        &mut self,
        src: &[Point2f],
        dst: &[Point2f],
        ransac: &RansacParams,
        max_hypotheses: usize,
    ) -> Result<bool, VisionError> {
        fit_hypotheses(src, dst, ransac, max_hypotheses, |fit| {
            self.verify(&fit.pose, fit.inlier_count())
        })?;
        Ok(self.is_done())
    }

    /// [`PoseSearch::consider_pairs`] for several groups of pairs (matches against each turn of
    /// the template): up to `max_hypotheses` poses are fitted to each group, then verified
    /// most inliers first until one is good enough, so that the cheap fits of every group
    /// decide which of the costly verifications to run first. One group is
    /// [`PoseSearch::consider_pairs`] exactly (its later fits are made only when needed).
    pub fn consider_pair_groups(
        &mut self,
        groups: &[Vec<Pair>],
        fragment_point: impl Fn(usize) -> Point2f,
        template_point: impl Fn(usize) -> Point2f,
        ransac: &RansacParams,
        max_hypotheses: usize,
    ) -> Result<bool, VisionError> {
        if let [pairs] = groups {
            return self.consider_pairs(pairs, fragment_point, template_point, ransac, max_hypotheses);
        }
        let mut fits = Vec::new();
        for pairs in groups {
            let (src, dst) = placed(pairs, &fragment_point, &template_point);
            fit_hypotheses(&src, &dst, ransac, max_hypotheses, |fit| {
                fits.push((fit.pose, fit.inlier_count()));
                Ok(false)
            })?;
        }
        fits.sort_by_key(|&(_, inliers)| std::cmp::Reverse(inliers));
        for (pose, inliers) in fits {
            if self.verify(&pose, inliers)? {
                break;
            }
        }
        Ok(self.is_done())
    }

    /// Verifies `pose` (fitted with `inliers` inliers), keeps it if it is the best so far, and
    /// says whether it is good enough to end the search.
    fn verify(&mut self, pose: &Similarity2, inliers: usize) -> Result<bool, VisionError> {
        let verification = self.pyramid.score(&self.fragment.gray, &self.fragment.mask, pose)?;
        let candidate = Located {
            pose: *pose,
            inliers,
            verification: Some(verification),
        };
        if self.best.as_ref().is_none_or(|b| verification_of(b) < verification) {
            self.best = Some(candidate.clone());
        }
        self.verified.push(candidate);
        Ok(verification >= self.good_enough)
    }

    /// The best-verified pose so far.
    pub fn best_pose(&self) -> Option<Similarity2> {
        self.best.as_ref().map(|b| b.pose)
    }

    /// Whether a good enough pose has been found.
    pub fn is_done(&self) -> bool {
        self.best
            .as_ref()
            .is_some_and(|b| verification_of(b) >= self.good_enough)
    }

    /// Up to `count` of the poses verified so far, best first, each placing the fragment's
    /// centre at least `min_apart_px` template pixels from those before it.
    pub fn leading_poses(&self, count: usize, min_apart_px: f64) -> Vec<Similarity2> {
        let mut ranked: Vec<&Located> = self.verified.iter().collect();
        ranked.sort_by(|a, b| verification_of(b).total_cmp(&verification_of(a)));
        let (width, height) = (self.fragment.gray.cols(), self.fragment.gray.rows());
        let centre = Point2::new(f64::from(width) / 2.0, f64::from(height) / 2.0);
        let mut chosen: Vec<(Similarity2, Point2<f64>)> = Vec::new();
        for located in ranked {
            let placed = located.pose.apply(centre);
            if chosen.len() < count && chosen.iter().all(|(_, p)| (p - placed).norm() >= min_apart_px) {
                chosen.push((located.pose, placed));
            }
        }
        chosen.into_iter().map(|(pose, _)| pose).collect()
    }

    /// The best pose, if it verifies at least `min_verification`.
    pub fn finish(self, min_verification: f64) -> Option<Located> {
        self.best.filter(|b| verification_of(b) >= min_verification)
    }
}

/// Tries the fragment at each of `turns_deg` in order, `match_turn` matching it at one turn
/// and saying whether the search is done, until one is; returns the turns tried. Every
/// turned method's search runs through here, so that they stop alike.
pub(crate) fn search_turns(
    turns_deg: &[f64],
    search: &mut PoseSearch,
    mut match_turn: impl FnMut(f64, &mut PoseSearch) -> Result<bool, VisionError>,
) -> Result<Vec<f64>, VisionError> {
    let mut tried = Vec::new();
    for &degrees in turns_deg {
        tried.push(degrees);
        if match_turn(degrees, search)? {
            break;
        }
    }
    Ok(tried)
}

/// The fragment and template points of `pairs`.
fn placed(
    pairs: &[Pair],
    fragment_point: impl Fn(usize) -> Point2f,
    template_point: impl Fn(usize) -> Point2f,
) -> (Vec<Point2f>, Vec<Point2f>) {
    pairs.iter().map(|p| (fragment_point(p.a), template_point(p.b))).unzip()
}

fn verification_of(located: &Located) -> f64 {
    located.verification.unwrap_or(-1.0)
}

/// `p` mapped through `pose`.
pub(crate) fn map_point(pose: &Similarity2, p: Point2f) -> Point2f {
    let q = pose.apply(Point2::new(f64::from(p.x), f64::from(p.y)));
    Point2f::new(q.x as f32, q.y as f32)
}

/// `image` mapped through `new_t_old` onto a `size` canvas, zero outside.
pub(crate) fn warp(
    image: &Mat,
    new_t_old: &Similarity2,
    size: (i32, i32),
    interpolation: i32,
) -> Result<Mat, VisionError> {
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
