//! How well a predicted pose matches the truth, as the study measured it: the mean distance
//! of the fragment's bounding-box corners under the two poses (in template pixels), the IoU of
//! the two footprints in the template, and the Good / Moderate / Failed grade.

use folio_core::Similarity2;
use folio_vision::warp::warp_by_pose;
use nalgebra::Point2;
use opencv::core::{self, Mat, Rect};
use opencv::imgproc;
use serde::{Deserialize, Serialize};

/// Corner MAE up to this many template pixels is Good.
pub const GOOD_MAX_PX: f64 = 8.0;
/// Corner MAE above [`GOOD_MAX_PX`] and up to this is Moderate; above it, Failed.
pub const MODERATE_MAX_PX: f64 = 22.0;

/// The study's grade of one localisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Grade {
    /// Corner MAE ≤ 8 px.
    Good,
    /// 8 px < corner MAE ≤ 22 px.
    Moderate,
    /// Corner MAE > 22 px, or no pose at all.
    Failed,
}

impl Grade {
    /// The grade of a corner MAE; `None` (nothing found) is Failed.
    pub fn of(mae_px: Option<f64>) -> Grade {
        match mae_px {
            Some(mae) if mae <= GOOD_MAX_PX => Grade::Good,
            Some(mae) if mae <= MODERATE_MAX_PX => Grade::Moderate,
            _ => Grade::Failed,
        }
    }
}

/// The four corners of a rectangle's pixel bounding box (pixel centres).
pub fn corners(bbox: Rect) -> [Point2<f64>; 4] {
    let (x0, y0) = (f64::from(bbox.x), f64::from(bbox.y));
    let (x1, y1) = (x0 + f64::from(bbox.width - 1), y0 + f64::from(bbox.height - 1));
    [
        Point2::new(x0, y0),
        Point2::new(x1, y0),
        Point2::new(x1, y1),
        Point2::new(x0, y1),
    ]
}

/// Mean distance, in template pixels, between the bounding-box corners mapped by the predicted
/// and by the true `template_T_fragment`.
pub fn corner_mae(bbox: Rect, predicted: &Similarity2, truth: &Similarity2) -> f64 {
    let corners = corners(bbox);
    corners
        .iter()
        .map(|&c| (predicted.apply(c) - truth.apply(c)).norm())
        .sum::<f64>()
        / corners.len() as f64
}

/// Intersection over union of the fragment mask's footprints in the template under the two
/// poses, computed on the template's pixel grid (`template_size` = width, height).
pub fn footprint_iou(
    mask: &Mat,
    predicted: &Similarity2,
    truth: &Similarity2,
    template_size: (i32, i32),
) -> opencv::Result<f64> {
    let size = core::Size::new(template_size.0, template_size.1);
    let footprint = |pose: &Similarity2| warp_by_pose(mask, pose, size, imgproc::INTER_NEAREST, core::BORDER_CONSTANT);
    let (a, b) = (footprint(predicted)?, footprint(truth)?);
    let (mut both, mut either) = (Mat::default(), Mat::default());
    core::bitwise_and_def(&a, &b, &mut both)?;
    core::bitwise_or_def(&a, &b, &mut either)?;
    let union = core::count_non_zero(&either)?;
    if union == 0 {
        return Ok(0.0);
    }
    Ok(f64::from(core::count_non_zero(&both)?) / f64::from(union))
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::Scalar;

    #[test]
    fn grades_follow_the_studys_thresholds() {
        assert_eq!(Grade::of(Some(0.0)), Grade::Good);
        assert_eq!(Grade::of(Some(8.0)), Grade::Good);
        assert_eq!(Grade::of(Some(8.5)), Grade::Moderate);
        assert_eq!(Grade::of(Some(22.0)), Grade::Moderate);
        assert_eq!(Grade::of(Some(22.1)), Grade::Failed);
        assert_eq!(Grade::of(None), Grade::Failed);
    }

    #[test]
    fn corner_mae_of_a_shift_is_the_shift() {
        let truth = Similarity2::translation(100.0, 50.0);
        let predicted = Similarity2::translation(103.0, 54.0);
        let mae = corner_mae(Rect::new(0, 0, 40, 30), &predicted, &truth);
        assert!((mae - 5.0).abs() < 1e-12);
        assert_eq!(corner_mae(Rect::new(0, 0, 40, 30), &truth, &truth), 0.0);
    }

    #[test]
    fn corner_mae_of_a_rotation_about_the_centre() {
        // A 180° turn about the box centre moves every corner by the box diagonal.
        let bbox = Rect::new(0, 0, 31, 41);
        let centre = Point2::new(15.0, 20.0);
        let predicted = Similarity2::about_point(1.0, std::f64::consts::PI, centre);
        let mae = corner_mae(bbox, &predicted, &Similarity2::identity());
        assert!((mae - 50.0).abs() < 1e-9, "{mae}");
    }

    #[test]
    fn iou_of_half_overlapping_squares_is_one_third() {
        let mask = Mat::new_rows_cols_with_default(20, 20, core::CV_8UC1, Scalar::all(255.0)).expect("mask");
        let truth = Similarity2::translation(10.0, 10.0);
        let predicted = Similarity2::translation(20.0, 10.0);
        let iou = footprint_iou(&mask, &predicted, &truth, (100, 100)).expect("iou");
        assert!((iou - 1.0 / 3.0).abs() < 1e-9, "{iou}");
        assert_eq!(footprint_iou(&mask, &truth, &truth, (100, 100)).expect("iou"), 1.0);
    }
}
