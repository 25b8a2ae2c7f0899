//! Masks at full resolution: refining a mask's boundary from the paper score, Otsu's
//! threshold, and filling small holes.
//!
//! A coarse mask (U²-Net's output is computed at 320×320, so its edge is several pixels off at
//! 1080p) is trusted away from its boundary. In a band of `band_px` on either side of the
//! boundary, each pixel is decided by its paper score against a threshold found by Otsu's
//! method over that fragment's own band: the band holds about as much table as paper, which is
//! where Otsu's method works best, and each fragment gets the threshold its paper needs.

use crate::morphology::morph;
use crate::VisionError;
use opencv::core::{self, Mat, Scalar, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;

/// Smallest difference between the band's two class means, in paper-score bytes, for a
/// fragment's own threshold to be trusted; a band without that contrast uses the threshold of
/// all bands together.
const MIN_CLASS_SEPARATION: f64 = 12.0;

/// The threshold that best splits a 256-bin histogram into two classes (Otsu), and the
/// distance between the two class means; `None` for an empty histogram.
pub fn otsu(histogram: &[u64; 256]) -> Option<(u8, f64)> {
    let total: u64 = histogram.iter().sum();
    if total == 0 {
        return None;
    }
    let total_sum: f64 = histogram.iter().enumerate().map(|(v, &n)| v as f64 * n as f64).sum();
    let (mut below, mut below_sum) = (0u64, 0.0f64);
    let mut best: Option<(u8, f64, f64)> = None;
    for (value, &count) in histogram.iter().enumerate().take(255) {
        below += count;
        below_sum += value as f64 * count as f64;
        let above = total - below;
        if below == 0 || above == 0 {
            continue;
        }
        let mean_below = below_sum / below as f64;
        let mean_above = (total_sum - below_sum) / above as f64;
        let between = below as f64 * above as f64 * (mean_above - mean_below).powi(2);
        if best.is_none_or(|(_, score, _)| between > score) {
            best = Some((value as u8, between, mean_above - mean_below));
        }
    }
    Some(best.map_or((0, 0.0), |(t, _, separation)| (t, separation)))
}

/// `coarse` (`CV_8UC1`, 0/255) with its boundary re-decided from `score` (`CV_8UC1` paper
/// score) within `band_px` of it.
pub fn refine_boundary(coarse: &Mat, score: &Mat, band_px: i32) -> Result<Mat, VisionError> {
    let inner = morph(coarse, imgproc::MORPH_ERODE, band_px)?;
    let outer = morph(coarse, imgproc::MORPH_DILATE, band_px)?;
    let mut labels = Mat::default();
    let regions = imgproc::connected_components(&outer, &mut labels, 8, core::CV_32S)? as usize;
    let (width, height) = (coarse.cols() as usize, coarse.rows() as usize);
    let inner_px = inner.data_bytes()?;
    let outer_px = outer.data_bytes()?;
    let score_px = score.data_bytes()?;
    let label_px = labels.data_typed::<i32>()?;
    let mut histograms = vec![[0u64; 256]; regions];
    let mut all_bands = [0u64; 256];
    for i in 0..width * height {
        if outer_px[i] != 0 && inner_px[i] == 0 {
            histograms[label_px[i] as usize][score_px[i] as usize] += 1;
            all_bands[score_px[i] as usize] += 1;
        }
    }
    let fallback = otsu(&all_bands).map_or(128, |(t, _)| t);
    let thresholds: Vec<u8> = histograms
        .iter()
        .map(|histogram| match otsu(histogram) {
            Some((t, separation)) if separation >= MIN_CLASS_SEPARATION => t,
            _ => fallback,
        })
        .collect();
    let mut refined = Mat::new_rows_cols_with_default(height as i32, width as i32, CV_8UC1, Scalar::all(0.0))?;
    let refined_px = refined.data_bytes_mut()?;
    for i in 0..width * height {
        let paper = inner_px[i] != 0 || (outer_px[i] != 0 && score_px[i] > thresholds[label_px[i] as usize]);
        refined_px[i] = if paper { 255 } else { 0 };
    }
    Ok(refined)
}

/// `mask` with its holes smaller than `max_hole_px` filled (ink on a dark table, specks), its
/// larger holes (burnt-through paper) kept.
pub fn fill_small_holes(mask: &Mat, max_hole_px: i32) -> Result<Mat, VisionError> {
    let mut background = Mat::default();
    core::bitwise_not_def(mask, &mut background)?;
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut centroids = Mat::default();
    let count = imgproc::connected_components_with_stats(
        &background,
        &mut labels,
        &mut stats,
        &mut centroids,
        4,
        core::CV_32S,
    )?;
    let (width, height) = (mask.cols(), mask.rows());
    let mut fill = vec![false; count as usize];
    for label in 1..count {
        let x = *stats.at_2d::<i32>(label, imgproc::CC_STAT_LEFT)?;
        let y = *stats.at_2d::<i32>(label, imgproc::CC_STAT_TOP)?;
        let w = *stats.at_2d::<i32>(label, imgproc::CC_STAT_WIDTH)?;
        let h = *stats.at_2d::<i32>(label, imgproc::CC_STAT_HEIGHT)?;
        let area = *stats.at_2d::<i32>(label, imgproc::CC_STAT_AREA)?;
        let touches_border = x == 0 || y == 0 || x + w == width || y + h == height;
        fill[label as usize] = !touches_border && area <= max_hole_px;
    }
    let mut filled = mask.try_clone()?;
    let label_px = labels.data_typed::<i32>()?;
    for (pixel, &label) in filled.data_bytes_mut()?.iter_mut().zip(label_px) {
        if fill[label as usize] {
            *pixel = 255;
        }
    }
    Ok(filled)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_splits_two_populations_between_them() {
        let mut histogram = [0u64; 256];
        histogram[20] = 500;
        histogram[30] = 300;
        histogram[180] = 400;
        histogram[200] = 400;
        let (threshold, separation) = otsu(&histogram).expect("non-empty");
        assert!((30..180).contains(&threshold), "{threshold}");
        assert!(separation > 150.0, "{separation}");
        assert_eq!(otsu(&[0; 256]), None);
    }

    #[test]
    fn small_holes_are_filled_and_large_ones_kept() {
        let mut mask = Mat::new_rows_cols_with_default(100, 100, CV_8UC1, Scalar::all(0.0)).expect("mat");
        imgproc::rectangle(
            &mut mask,
            core::Rect::new(10, 10, 80, 80),
            Scalar::all(255.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .expect("draw");
        imgproc::rectangle(
            &mut mask,
            core::Rect::new(20, 20, 3, 3),
            Scalar::all(0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .expect("draw");
        imgproc::rectangle(
            &mut mask,
            core::Rect::new(50, 50, 20, 20),
            Scalar::all(0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .expect("draw");
        let filled = fill_small_holes(&mask, 50).expect("fill");
        assert_eq!(*filled.at_2d::<u8>(21, 21).expect("px"), 255);
        assert_eq!(*filled.at_2d::<u8>(60, 60).expect("px"), 0);
        assert_eq!(*filled.at_2d::<u8>(5, 5).expect("px"), 0);
    }
}
