//! Decoding the networks that predict keypoints per 8×8 cell (XFeat, SuperPoint): 65 logits
//! per cell (the cell's 64 positions and "no keypoint") and a descriptor map at 1/8 of the
//! resolution.
//!
//! A softmax over each cell's logits, without the last channel, is laid out as the cell's 8×8
//! block of a full-resolution heatmap. Keypoints are its local maxima above a threshold, away
//! from the border, scored by the heatmap (times a reliability map, for XFeat); the strongest
//! are kept. Their descriptors are the channel-normalised map sampled bilinearly at the
//! keypoint (pixel centres aligned: (x + 0.5) / 8 − 0.5) and normalised again.

use super::keypoints::{is_local_max, strongest, unit_length, Keypoints};
use opencv::core::Point2f;

/// What a cell network gave for one (padded) image, each map row-major per channel.
pub(crate) struct CellOutputs<'a> {
    /// [65, cells_h, cells_w] keypoint logits.
    pub logits: &'a [f32],
    /// [feature_dim, cells_h, cells_w] descriptors.
    pub feats: &'a [f32],
    /// Values per descriptor.
    pub feature_dim: usize,
    /// [1, cells_h, cells_w] reliability that multiplies the score, if the network has one.
    pub reliability: Option<&'a [f32]>,
    /// Cells across and down.
    pub cells: (usize, usize),
}

/// How keypoints are picked from the heatmap.
pub(crate) struct CellDecoding {
    /// Heatmap value a keypoint must exceed.
    pub threshold: f32,
    /// Side of the non-maximum suppression window.
    pub nms_side: usize,
    /// Keypoints closer than this to the image's edge are dropped.
    pub border_px: usize,
}

/// The `top_k` strongest keypoints of an image of `size` (within the padded one the outputs
/// cover) where `mask` (row-major over `size`; `None` = everywhere) is nonzero.
pub(crate) fn decode_cells(
    outputs: &CellOutputs,
    decoding: &CellDecoding,
    mask: Option<&[u8]>,
    (width, height): (usize, usize),
    top_k: usize,
) -> Keypoints {
    let (cells_w, cells_h) = outputs.cells;
    let heatmap = spread_cells(outputs.logits, cells_w, cells_h);
    let padded = (cells_w * 8, cells_h * 8);
    let border = decoding.border_px;
    let mut candidates = Vec::new();
    for y in border..height.saturating_sub(border) {
        for x in border..width.saturating_sub(border) {
            if mask.is_some_and(|m| m[y * width + x] == 0) {
                continue;
            }
            let value = heatmap[y * padded.0 + x];
            if value > decoding.threshold && is_local_max(&heatmap, padded, (x, y), decoding.nms_side) {
                let (cx, cy) = cell_coordinates(x, y);
                let reliability = outputs
                    .reliability
                    .map_or(1.0, |r| bilinear(r, cells_w, cells_h, 0, cx, cy));
                candidates.push((value * reliability, x, y));
            }
        }
    }
    let unit_feats = normalise_channels(outputs.feats, cells_w * cells_h);
    let mut keypoints = Keypoints::default();
    for (score, x, y) in strongest(candidates, top_k) {
        let (cx, cy) = cell_coordinates(x, y);
        let descriptor = (0..outputs.feature_dim)
            .map(|c| bilinear(&unit_feats, cells_w, cells_h, c, cx, cy))
            .collect();
        keypoints.points.push(Point2f::new(x as f32, y as f32));
        keypoints.scores.push(score);
        keypoints.descriptors.extend(unit_length(descriptor));
    }
    keypoints
}

/// The full-resolution heatmap: each cell's softmax over 65 logits, without the last
/// ("no keypoint") channel, laid out as its 8×8 block (channel `8·row + column`).
fn spread_cells(logits: &[f32], cells_w: usize, cells_h: usize) -> Vec<f32> {
    let plane = cells_w * cells_h;
    let width = cells_w * 8;
    let mut heatmap = vec![0.0f32; plane * 64];
    for cy in 0..cells_h {
        for cx in 0..cells_w {
            let cell = cy * cells_w + cx;
            let peak = (0..65)
                .map(|c| logits[c * plane + cell])
                .fold(f32::NEG_INFINITY, f32::max);
            let total: f32 = (0..65).map(|c| (logits[c * plane + cell] - peak).exp()).sum();
            for c in 0..64 {
                let value = (logits[c * plane + cell] - peak).exp() / total;
                let (row, column) = (c / 8, c % 8);
                heatmap[(cy * 8 + row) * width + cx * 8 + column] = value;
            }
        }
    }
    heatmap
}

/// A full-resolution pixel's position on the 1/8 grid, pixel centres aligned.
fn cell_coordinates(x: usize, y: usize) -> (f32, f32) {
    ((x as f32 + 0.5) / 8.0 - 0.5, (y as f32 + 0.5) / 8.0 - 0.5)
}

/// Channel `channel` of a `[C, h, w]` map at (x, y), bilinear, clamped at the edges.
fn bilinear(map: &[f32], width: usize, height: usize, channel: usize, x: f32, y: f32) -> f32 {
    let plane = &map[channel * width * height..(channel + 1) * width * height];
    let x = x.clamp(0.0, (width - 1) as f32);
    let y = y.clamp(0.0, (height - 1) as f32);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(width - 1), (y0 + 1).min(height - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let top = plane[y0 * width + x0] * (1.0 - fx) + plane[y0 * width + x1] * fx;
    let bottom = plane[y1 * width + x0] * (1.0 - fx) + plane[y1 * width + x1] * fx;
    top * (1.0 - fy) + bottom * fy
}

/// `[C, n]` features with each of the `n` positions' C-vector scaled to unit length.
fn normalise_channels(feats: &[f32], positions: usize) -> Vec<f32> {
    let channels = feats.len() / positions.max(1);
    let mut out = feats.to_vec();
    for p in 0..positions {
        let norm = (0..channels)
            .map(|c| feats[c * positions + p].powi(2))
            .sum::<f32>()
            .sqrt()
            .max(1e-12);
        for c in 0..channels {
            out[c * positions + p] /= norm;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_spreads_into_its_8x8_block_row_by_row() {
        // Two cells side by side; channel 8·3 + 5 dominates the first, "no keypoint" the second.
        let (cells_w, cells_h) = (2, 1);
        let mut logits = vec![0.0f32; 65 * cells_w * cells_h];
        logits[(8 * 3 + 5) * cells_w] = 20.0;
        logits[64 * cells_w + 1] = 20.0;
        let heatmap = spread_cells(&logits, cells_w, cells_h);
        let width = 8 * cells_w;
        let (peak, _) = heatmap.iter().enumerate().fold(
            (0, f32::MIN),
            |(bi, bv), (i, &v)| if v > bv { (i, v) } else { (bi, bv) },
        );
        assert_eq!((peak % width, peak / width), (5, 3));
        assert!(heatmap[peak] > 0.99);
        let second_cell_max = (0..8)
            .flat_map(|y| (8..16).map(move |x| (x, y)))
            .map(|(x, y)| heatmap[y * width + x])
            .fold(0.0, f32::max);
        assert!(second_cell_max < 1e-6, "{second_cell_max}");
    }

    #[test]
    fn bilinear_sampling_interpolates_between_cells() {
        let map = [0.0, 10.0, 20.0, 30.0];
        assert!((bilinear(&map, 2, 2, 0, 0.5, 0.5) - 15.0).abs() < 1e-6);
        assert_eq!(bilinear(&map, 2, 2, 0, -3.0, 0.0), 0.0);
        assert_eq!(cell_coordinates(3, 3), (-0.0625, -0.0625));
    }
}
