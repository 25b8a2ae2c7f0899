//! A located pose polished against the template seen through it. Warped into the fragment's
//! frame, the template differs from the fragment by a small correction, so each fragment
//! keypoint is matched only among the template's keypoints a few pixels away: many more pairs
//! than a search over the whole template keeps, and the similarity fitted to them is finer.
//! A polish that would move the pose far, or that too few pairs support, is refused and the
//! pose kept.

use crate::images::{FragmentImage, Template};
use crate::pose_fit::{fit_similarity, RansacParams};
use crate::sift::features::{extract_sift, Features, SiftParams};
use crate::warp::warp_by_pose;
use crate::VisionError;
use folio_core::Similarity2;
use opencv::core::{self, Point2f, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// How far the polish may look and move.
#[derive(Debug, Clone, PartialEq)]
pub struct PolishParams {
    /// A fragment keypoint's partner lies within this distance in the warped template, pixels.
    pub search_radius_px: f32,
    /// The nearest descriptor must beat the second nearest within the radius by this ratio.
    pub ratio: f32,
    /// Fewest pairs supporting the correction.
    pub min_inliers: usize,
    /// RANSAC's inlier threshold, pixels.
    pub threshold_px: f64,
    /// The most the correction may move the fragment's centre, pixels.
    pub max_shift_px: f64,
    /// The most it may turn the pose, degrees.
    pub max_turn_deg: f64,
    /// The most it may change the scale, as a fraction.
    pub max_scale_change: f64,
}

impl Default for PolishParams {
    fn default() -> Self {
        Self {
            search_radius_px: 6.0,
            ratio: 0.9,
            min_inliers: 12,
            threshold_px: 1.5,
            max_shift_px: 4.0,
            max_turn_deg: 3.0,
            max_scale_change: 0.03,
        }
    }
}

/// `template_t_fragment` polished, or `None` when the polish is refused (the pose stands).
pub fn polish_pose(
    fragment: &FragmentImage,
    template: &Template,
    template_t_fragment: &Similarity2,
    params: &PolishParams,
) -> Result<Option<Similarity2>, VisionError> {
    let size = Size::new(fragment.gray.cols(), fragment.gray.rows());
    let seen = warp_by_pose(
        &template.gray,
        template_t_fragment,
        size,
        imgproc::INTER_LINEAR | imgproc::WARP_INVERSE_MAP,
        core::BORDER_CONSTANT,
    )?;
    let sift = SiftParams::default();
    let ours = extract_sift(&fragment.gray, &fragment.mask, &sift)?;
    let theirs = extract_sift(&seen, &fragment.mask, &sift)?;
    let (from, to) = nearby_pairs(&ours, &theirs, params)?;
    let fit_params = RansacParams {
        threshold_px: params.threshold_px,
        min_inliers: params.min_inliers,
        ..RansacParams::default()
    };
    let Some(fit) = fit_similarity(&from, &to, &fit_params)? else {
        return Ok(None);
    };
    // `fit.pose` takes a fragment pixel to where its content lies in the warped template.
    let correction = fit.pose;
    let centre = nalgebra::Point2::new(f64::from(size.width) / 2.0, f64::from(size.height) / 2.0);
    let shift = (correction.apply(centre) - centre).norm();
    let turn = correction.angle_rad().to_degrees().abs();
    let scale_change = (correction.scale() - 1.0).abs();
    if shift > params.max_shift_px || turn > params.max_turn_deg || scale_change > params.max_scale_change {
        return Ok(None);
    }
    Ok(Some(template_t_fragment.then_after(&correction)))
}

/// Each of `ours`' keypoints paired with the nearest descriptor among `theirs`' keypoints
/// within the search radius, where it beats the second nearest there by the ratio.
fn nearby_pairs(
    ours: &Features,
    theirs: &Features,
    params: &PolishParams,
) -> Result<(Vec<Point2f>, Vec<Point2f>), VisionError> {
    let (mut from, mut to) = (Vec::new(), Vec::new());
    let radius_sq = params.search_radius_px * params.search_radius_px;
    for (i, a) in ours.keypoints.iter().enumerate() {
        let descriptor = ours.descriptors.row(i32::try_from(i).unwrap_or(i32::MAX))?;
        let (mut best, mut second) = ((f64::INFINITY, usize::MAX), f64::INFINITY);
        for (j, b) in theirs.keypoints.iter().enumerate() {
            let (dx, dy) = (a.x - b.x, a.y - b.y);
            if dx * dx + dy * dy > radius_sq {
                continue;
            }
            let other = theirs.descriptors.row(i32::try_from(j).unwrap_or(i32::MAX))?;
            let distance = core::norm2(&descriptor, &other, core::NORM_L2, &core::no_array())?;
            if distance < best.0 {
                second = best.0;
                best = (distance, j);
            } else if distance < second {
                second = distance;
            }
        }
        let Some(b) = theirs.keypoints.get(best.1) else {
            continue;
        };
        if best.0 < f64::from(params.ratio) * second {
            from.push(Point2f::new(a.x, a.y));
            to.push(Point2f::new(b.x, b.y));
        }
    }
    Ok((from, to))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use opencv::core::{Mat, Scalar, CV_8UC1};

    /// A 240 × 180 fragment cut from a real page at a known pose, and the template.
    fn fragment_of_page() -> (FragmentImage, Template, Similarity2) {
        let path = format!(
            "{}/../data/references/handwritten/letter-1882.jpg",
            env!("CARGO_MANIFEST_DIR")
        );
        let template = Template::load(std::path::Path::new(&path)).unwrap();
        let template_t_fragment = Similarity2::new(1.1, 0.35, 600.0, 500.0);
        let gray = warp_by_pose(
            &template.gray,
            &template_t_fragment,
            Size::new(240, 180),
            imgproc::INTER_CUBIC | imgproc::WARP_INVERSE_MAP,
            core::BORDER_CONSTANT,
        )
        .unwrap();
        let mut mask = Mat::new_rows_cols_with_default(180, 240, CV_8UC1, Scalar::all(0.0)).unwrap();
        let torn = opencv::core::Vector::<opencv::core::Point>::from_slice(&[
            opencv::core::Point::new(10, 20),
            opencv::core::Point::new(225, 8),
            opencv::core::Point::new(232, 170),
            opencv::core::Point::new(40, 150),
        ]);
        imgproc::fill_convex_poly_def(&mut mask, &torn, Scalar::all(255.0)).unwrap();
        let fragment = FragmentImage {
            name: "cut".into(),
            gray,
            mask,
        };
        (fragment, template, template_t_fragment)
    }

    /// The largest distance between two poses over the fragment's corners, pixels of the
    /// template.
    fn pose_gap(a: &Similarity2, b: &Similarity2) -> f64 {
        [(0.0, 0.0), (240.0, 0.0), (240.0, 180.0), (0.0, 180.0)]
            .iter()
            .map(|&(x, y)| (a.apply(Point2::new(x, y)) - b.apply(Point2::new(x, y))).norm())
            .fold(0.0, f64::max)
    }

    #[test]
    fn a_pose_off_by_a_degree_and_pixels_is_polished_to_the_truth() {
        let (fragment, template, truth) = fragment_of_page();
        let off = truth
            .then_after(&Similarity2::about_point(
                1.005,
                1.5f64.to_radians(),
                Point2::new(120.0, 90.0),
            ))
            .then_after(&Similarity2::translation(1.5, -1.0));
        assert!(pose_gap(&off, &truth) > 4.0);
        let polished = polish_pose(&fragment, &template, &off, &PolishParams::default())
            .unwrap()
            .expect("a small error is polished");
        let gap = pose_gap(&polished, &truth);
        let turn = (polished.angle_rad() - truth.angle_rad()).to_degrees().abs();
        assert!(gap < 0.5 && turn < 0.1, "left {gap:.2} px, {turn:.3} deg");
    }

    #[test]
    fn a_pose_far_off_is_refused_not_moved() {
        let (fragment, template, truth) = fragment_of_page();
        let far = truth.then_after(&Similarity2::about_point(
            1.0,
            12f64.to_radians(),
            Point2::new(120.0, 90.0),
        ));
        assert!(polish_pose(&fragment, &template, &far, &PolishParams::default())
            .unwrap()
            .is_none());
    }
}
