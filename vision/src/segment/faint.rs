//! Fragments whose paper is barely unlike the table, such as a dark photograph on dark felt.
//!
//! Pixel by pixel, about half of such a fragment scores as table-like, so the flood from the
//! bare table reaches deep into it, and what is left of it is ragged and may be split in parts
//! at the necks of that rag. Averaged over a few pixels, though, its paper is clearly unlike the
//! table (on the benchmark's dark felt: 3.5 spreads against 1 for the felt), so such a fragment
//! is cut out again from the paper score smoothed around it: every pixel near it whose smoothed
//! score is above [`EDGE_SPREADS`] and that no other fragment is close to, holes filled.

use super::instances::fragment_from_mask;
use super::refine::fill_small_holes;
use super::SegmentedFragment;
use crate::morphology::{grow_square, parts_touching};
use crate::VisionError;
use opencv::core::{self, Mat, Point, Rect, Scalar, Size, CV_32FC1, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;

/// Standard deviation of the Gaussian that smooths the paper score, pixels.
const SMOOTHING_PX: f64 = 1.5;
/// Smoothed score (in table spreads) above which a pixel is the faint fragment's paper.
const EDGE_SPREADS: f64 = 2.5;
/// How far beyond the fragment's first outline its paper is looked for, pixels: the flood can
/// take a band tens of pixels deep off a faint fragment's edge, or a whole part of it that the
/// split then cut away.
const REACH_PX: i32 = 48;
/// A pixel this close to another fragment is left to it (nearly touching fragments lie 2 px
/// apart and more), pixels.
const CLEARANCE_PX: i32 = 2;

/// `fragments[faint]` cut out again from `score` (`CV_8UC1` paper score, `score_gain` bytes per
/// table spread) smoothed around it, the other fragments kept clear of; unchanged when the
/// smoothed score finds less of it than the first outline had.
pub fn regrow(
    fragments: &[SegmentedFragment],
    faint: usize,
    score: &Mat,
    score_gain: f64,
) -> Result<SegmentedFragment, VisionError> {
    let fragment = &fragments[faint];
    let [x, y, w, h] = fragment.record.bbox;
    let window = Rect::new(x - REACH_PX, y - REACH_PX, w + 2 * REACH_PX, h + 2 * REACH_PX)
        & Rect::new(0, 0, score.cols(), score.rows());
    let others = others_in(fragments, faint, window)?;
    let smoothed = smoothed_spreads(&Mat::roi(score, window)?.try_clone()?, &others, score_gain)?;
    let others = grow_square(&others, CLEARANCE_PX)?;
    let own = own_in(fragment, window)?;
    let smoothed_px = smoothed.data_typed::<f32>()?;
    let others_px = others.data_bytes()?;
    let mut paper = Mat::new_rows_cols_with_default(window.height, window.width, CV_8UC1, Scalar::all(0.0))?;
    for (i, pixel) in paper.data_bytes_mut()?.iter_mut().enumerate() {
        if f64::from(smoothed_px[i]) > EDGE_SPREADS && others_px[i] == 0 {
            *pixel = 255;
        }
    }
    let paper = fill_small_holes(&parts_touching(&paper, &own, 8)?, i32::MAX)?;
    let area = core::count_non_zero(&paper)?;
    if u64::try_from(area).unwrap_or(0) <= fragment.record.area_px {
        return Ok(fragment.clone());
    }
    let bbox = imgproc::bounding_rect(&paper)?;
    let mask = Mat::roi(&paper, bbox)?.try_clone()?;
    let mut regrown = fragment_from_mask(mask, bbox + Point::new(window.x, window.y))?;
    regrown.record.index = fragment.record.index;
    Ok(regrown)
}

/// `score` (`CV_8UC1`, `score_gain` bytes per spread) in spreads, smoothed by a Gaussian over
/// the pixels that are not `others` (`CV_8UC1`), so that a bright neighbour does not bleed
/// into it.
fn smoothed_spreads(score: &Mat, others: &Mat, score_gain: f64) -> Result<Mat, VisionError> {
    let mut free = Mat::default();
    core::bitwise_not_def(others, &mut free)?;
    let mut weight = Mat::default();
    free.convert_to(&mut weight, CV_32FC1, 1.0 / 255.0, 0.0)?;
    let mut spreads = Mat::default();
    score.convert_to(&mut spreads, CV_32FC1, 1.0 / score_gain, 0.0)?;
    let mut weighted = Mat::default();
    core::multiply_def(&spreads, &weight, &mut weighted)?;
    let blur = |source: &Mat| -> Result<Mat, VisionError> {
        let mut out = Mat::default();
        imgproc::gaussian_blur_def(source, &mut out, Size::new(0, 0), SMOOTHING_PX)?;
        Ok(out)
    };
    let (sum, total) = (blur(&weighted)?, blur(&weight)?);
    let mut smoothed = Mat::default();
    core::divide2_def(&sum, &total, &mut smoothed)?;
    Ok(smoothed)
}

/// `fragment`'s mask placed in `window`.
fn own_in(fragment: &SegmentedFragment, window: Rect) -> Result<Mat, VisionError> {
    let mut own = Mat::new_rows_cols_with_default(window.height, window.width, CV_8UC1, Scalar::all(0.0))?;
    paste(&mut own, fragment, window)?;
    Ok(own)
}

/// Every fragment's mask but `fragments[faint]`'s, placed in `window`.
fn others_in(fragments: &[SegmentedFragment], faint: usize, window: Rect) -> Result<Mat, VisionError> {
    let mut others = Mat::new_rows_cols_with_default(window.height, window.width, CV_8UC1, Scalar::all(0.0))?;
    for (k, fragment) in fragments.iter().enumerate() {
        if k != faint {
            paste(&mut others, fragment, window)?;
        }
    }
    Ok(others)
}

/// Sets the pixels of `fragment`'s mask that fall inside `window` in `canvas` (which covers
/// `window`).
fn paste(canvas: &mut Mat, fragment: &SegmentedFragment, window: Rect) -> Result<(), VisionError> {
    let [x, y, w, h] = fragment.record.bbox;
    let overlap = Rect::new(x, y, w, h) & window;
    if overlap.width <= 0 || overlap.height <= 0 {
        return Ok(());
    }
    let source = Mat::roi(&fragment.mask, overlap - Point::new(x, y))?;
    let mut target = Mat::roi_mut(canvas, overlap - Point::new(window.x, window.y))?;
    let mut merged = Mat::default();
    core::bitwise_or(&target, &source, &mut merged, &core::no_array())?;
    merged.copy_to(&mut target)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GAIN: f64 = 4.0;

    /// A 120×80 score map: table (below 2 spreads), a faint disc of radius 20 around (40, 40)
    /// whose pixels alternate between 1.5 and 5.5 spreads, and a bright fragment from x = 63
    /// on, 2 px clear of the disc.
    fn scene() -> Mat {
        let mut score = Mat::new_rows_cols_with_default(80, 120, CV_8UC1, Scalar::all(0.0)).expect("score");
        for (i, pixel) in score.data_bytes_mut().expect("bytes").iter_mut().enumerate() {
            let (x, y) = ((i % 120) as f64, (i / 120) as f64);
            *pixel = if x >= 63.0 {
                200
            } else if (x - 40.0).hypot(y - 40.0) <= 20.0 {
                if (i + i / 120) % 2 == 0 {
                    6
                } else {
                    22
                }
            } else {
                (i * 7 % 8) as u8
            };
        }
        score
    }

    /// The fragment covering `bbox` of the map where `inside(x, y)`.
    fn fragment(bbox: Rect, inside: impl Fn(i32, i32) -> bool) -> SegmentedFragment {
        let mut mask =
            Mat::new_rows_cols_with_default(bbox.height, bbox.width, CV_8UC1, Scalar::all(0.0)).expect("mask");
        for (i, pixel) in mask.data_bytes_mut().expect("bytes").iter_mut().enumerate() {
            let (x, y) = (bbox.x + i as i32 % bbox.width, bbox.y + i as i32 / bbox.width);
            if inside(x, y) {
                *pixel = 255;
            }
        }
        fragment_from_mask(mask, bbox).expect("fragment")
    }

    #[test]
    fn a_ragged_faint_fragment_is_regrown_whole_and_clear_of_its_neighbour() {
        let score = scene();
        // What the flood left of the disc: a rag of 4 px squares.
        let ragged = fragment(Rect::new(20, 20, 41, 41), |x, y| {
            in_disc(x, y) && (x / 4 + y / 4) % 2 == 0
        });
        let bright = fragment(Rect::new(63, 0, 57, 80), |_, _| true);
        let fragments = [ragged, bright];
        let regrown = regrow(&fragments, 0, &score, GAIN).expect("regrow");
        let [x, _, w, h] = regrown.record.bbox;
        assert!(x + w <= 61, "reaches x = {} beside the bright fragment", x + w - 1);
        assert_covers_the_disc(&regrown);
        assert!(h <= 43, "{h} px high");
    }

    /// Whether `x, y` lies in the faint disc of [`scene`].
    fn in_disc(x: i32, y: i32) -> bool {
        f64::from(x - 40).hypot(f64::from(y - 40)) <= 20.0
    }

    /// Asserts that `regrown` covers the faint disc of [`scene`] with an IoU of at least 0.9.
    fn assert_covers_the_disc(regrown: &SegmentedFragment) {
        let whole = fragment(Rect::new(20, 20, 41, 41), in_disc);
        let [x, y, w, _] = regrown.record.bbox;
        let mut overlap = 0u64;
        for (i, &value) in regrown.mask.data_bytes().expect("bytes").iter().enumerate() {
            let (px, py) = (x + i as i32 % w, y + i as i32 / w);
            if value != 0 && in_disc(px, py) {
                overlap += 1;
            }
        }
        let iou = overlap as f64 / (regrown.record.area_px + whole.record.area_px - overlap) as f64;
        assert!(
            iou >= 0.9,
            "IoU {iou} with the disc ({} px regrown, {} in the disc, bbox {:?})",
            regrown.record.area_px,
            whole.record.area_px,
            regrown.record.bbox
        );
    }

    #[test]
    fn a_faint_fragment_is_regrown_far_beyond_the_part_the_flood_left() {
        // Only the disc's left quarter was left: the rest lies up to 30 px beyond its box.
        let left = fragment(Rect::new(20, 20, 10, 41), in_disc);
        let bright = fragment(Rect::new(63, 0, 57, 80), |_, _| true);
        let regrown = regrow(&[left, bright], 0, &scene(), GAIN).expect("regrow");
        assert_covers_the_disc(&regrown);
    }

    #[test]
    fn a_fragment_the_smoothed_score_finds_less_of_is_kept_as_it_was() {
        let score = scene();
        // A piece of plain table taken for paper: the smoothed score finds nothing there.
        let speck = fragment(Rect::new(5, 60, 12, 12), |_, _| true);
        let fragments = [speck.clone()];
        let kept = regrow(&fragments, 0, &score, GAIN).expect("regrow");
        assert_eq!(
            (kept.record.bbox, kept.record.area_px),
            (speck.record.bbox, speck.record.area_px)
        );
    }
}
