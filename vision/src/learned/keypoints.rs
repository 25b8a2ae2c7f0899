//! What the keypoint networks share around their graphs: the padded input tensor, non-maximum
//! suppression on a heatmap, keeping the strongest candidates, and the keypoint set itself.

use crate::VisionError;
use ndarray::Array4;
use opencv::core::{self, Mat, Point2f, Scalar};
use opencv::prelude::*;
use std::ops::Range;

/// Keypoints of one image.
#[derive(Debug, Clone, Default)]
pub struct Keypoints {
    /// Positions in image pixels.
    pub points: Vec<Point2f>,
    /// The network's score of each, highest first.
    pub scores: Vec<f32>,
    /// The descriptors, L2-normalised, row-major, one per point.
    pub descriptors: Vec<f32>,
}

/// Keypoints pooled from several views of one image (sizes, turns), in that image's pixels,
/// with the range of each group of views that is matched on its own.
#[derive(Debug, Clone, Default)]
pub struct PooledKeypoints {
    /// Every view's keypoints, group after group.
    pub keypoints: Keypoints,
    /// The indices into `keypoints` of each group, in order, without gaps.
    pub groups: Vec<Range<usize>>,
}

/// An 8-bit gray image as a `[1, channels, H, W]` tensor in [0, 1] (the gray value in every
/// channel), padded at the bottom and right by replicating the edge to a multiple of
/// `multiple`, and to at least `min_side`. Returns the tensor and the padded width and height.
pub(crate) fn padded_input(
    gray: &Mat,
    multiple: usize,
    min_side: usize,
    channels: usize,
) -> Result<(Array4<f32>, usize, usize), VisionError> {
    let (width, height) = (gray.cols() as usize, gray.rows() as usize);
    let padded = |side: usize| side.max(min_side).div_ceil(multiple).max(1) * multiple;
    let (padded_w, padded_h) = (padded(width), padded(height));
    let mut padded = Mat::default();
    core::copy_make_border(
        gray,
        &mut padded,
        0,
        (padded_h - height) as i32,
        0,
        (padded_w - width) as i32,
        core::BORDER_REPLICATE,
        Scalar::all(0.0),
    )?;
    let pixels = padded.data_bytes()?;
    let input = Array4::from_shape_fn((1, channels, padded_h, padded_w), |(_, _, y, x)| {
        f32::from(pixels[y * padded_w + x]) / 255.0
    });
    Ok((input, padded_w, padded_h))
}

/// Whether `heatmap` (row-major, `width` × `height`) at (x, y) is the largest value of the
/// `side` × `side` window around it (ties allowed).
pub(crate) fn is_local_max(
    heatmap: &[f32],
    (width, height): (usize, usize),
    (x, y): (usize, usize),
    side: usize,
) -> bool {
    let value = heatmap[y * width + x];
    let reach = side / 2;
    for ny in y.saturating_sub(reach)..=(y + reach).min(height - 1) {
        for nx in x.saturating_sub(reach)..=(x + reach).min(width - 1) {
            if heatmap[ny * width + nx] > value {
                return false;
            }
        }
    }
    true
}

/// The `top_k` candidates (score, x, y) with the highest scores, highest first.
pub(crate) fn strongest(mut candidates: Vec<(f32, usize, usize)>, top_k: usize) -> Vec<(f32, usize, usize)> {
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
    candidates.truncate(top_k);
    candidates
}

/// `values` scaled to unit length (left alone when they are all zero).
pub(crate) fn unit_length(mut values: Vec<f32>) -> Vec<f32> {
    let norm = values.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-12);
    values.iter_mut().for_each(|v| *v /= norm);
    values
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_peak_is_a_local_maximum_and_its_neighbours_are_not() {
        let mut heatmap = vec![0.0f32; 7 * 5];
        heatmap[2 * 7 + 3] = 1.0;
        heatmap[2 * 7 + 5] = 0.5;
        assert!(is_local_max(&heatmap, (7, 5), (3, 2), 5));
        assert!(
            !is_local_max(&heatmap, (7, 5), (5, 2), 5),
            "within 2 px of a higher peak"
        );
        assert!(
            is_local_max(&heatmap, (7, 5), (5, 2), 3),
            "a 3 × 3 window does not reach it"
        );
    }

    #[test]
    fn the_input_is_padded_by_replicating_the_edge() {
        let gray = Mat::from_slice_2d(&[[0u8, 255], [51, 102]]).expect("mat");
        let (input, w, h) = padded_input(&gray, 4, 1, 3).expect("pad");
        assert_eq!((w, h), (4, 4));
        let (_, w, h) = padded_input(&gray, 4, 9, 1).expect("pad");
        assert_eq!((w, h), (12, 12), "at least 9, a multiple of 4");
        assert_eq!(input.shape(), [1, 3, 4, 4]);
        assert_eq!(input[(0, 2, 0, 3)], 1.0);
        assert!((input[(0, 0, 3, 0)] - 0.2).abs() < 1e-6);
        assert_eq!(
            strongest(vec![(0.1, 0, 0), (0.9, 1, 1), (0.5, 2, 2)], 2),
            [(0.9, 1, 1), (0.5, 2, 2)]
        );
        assert_eq!(unit_length(vec![3.0, 4.0]), [0.6, 0.8]);
    }
}
