//! SuperPoint (CVPRW 2018) keypoints and descriptors from an ONNX graph of the contract that
//! `scripts/models/export_superpoint.py` writes: `image` [1, 1, H, W] (gray in [0, 1], H and W
//! multiples of 8) in; `keypoint_logits` [1, 65, H/8, W/8] and `descriptors` [1, 256, H/8, W/8]
//! out.
//!
//! No registry holds SuperPoint's weights: a user exports the official checkpoint with that
//! script and puts `superpoint.onnx` in the model store. The set-up exports the same
//! architecture with random weights (`superpoint-random.onnx`) to test this runner.
//!
//! Decoding ([`super::cells`]) as SuperGlue's SuperPoint does: keypoints are the heatmap's
//! maxima within 4 px (a 9×9 window) above 0.005, at least 4 px from the border; descriptors are
//! sampled bilinearly from the normalised map and normalised again. The image is padded
//! (replicated edge) to a multiple of 8, so coordinates need no correction.

use super::cells::{decode_cells, CellDecoding, CellOutputs};
use super::keypoints::{padded_input, Keypoints};
use crate::onnx::{contiguous, Graph, ModelStore};
use crate::VisionError;
use opencv::core::Mat;
use opencv::prelude::*;

/// The model file in the store (the official weights, exported by the user).
pub const MODEL_FILE: &str = "superpoint.onnx";
/// Values per descriptor.
pub const DESCRIPTOR_DIM: usize = 256;
/// SuperGlue's defaults.
const DECODING: CellDecoding = CellDecoding {
    threshold: 0.005,
    nms_side: 9,
    border_px: 4,
};

/// A loaded SuperPoint graph.
pub struct SuperPoint {
    graph: Graph,
}

impl SuperPoint {
    /// Loads `file` (normally [`MODEL_FILE`]) from `store`, to run on `threads` CPU threads.
    pub fn load(store: &ModelStore, file: &str, threads: usize) -> Result<Self, VisionError> {
        Ok(Self {
            graph: Graph::open(store, file, threads)?,
        })
    }

    /// The `top_k` strongest keypoints of `gray` (8-bit) where `mask` (8-bit, nonzero =
    /// usable; `None` = everywhere) is set.
    pub fn detect(&mut self, gray: &Mat, mask: Option<&Mat>, top_k: usize) -> Result<Keypoints, VisionError> {
        let (width, height) = (gray.cols() as usize, gray.rows() as usize);
        let (input, padded_w, padded_h) = padded_input(gray, 8, 1, 1)?;
        let cells = (padded_w / 8, padded_h / 8);
        let mask_px = mask.map(|m| m.data_bytes()).transpose()?;
        self.graph.run_image(&input, |outputs| {
            let shapes: Vec<&[usize]> = outputs.iter().map(|o| o.shape()).collect();
            let expected: [&[usize]; 2] = [&[1, 65, cells.1, cells.0], &[1, DESCRIPTOR_DIM, cells.1, cells.0]];
            let [logits, descriptors] = outputs else {
                return Err(wrong_outputs(&shapes, &expected, (padded_w, padded_h)));
            };
            if shapes != expected {
                return Err(wrong_outputs(&shapes, &expected, (padded_w, padded_h)));
            }
            let outputs = CellOutputs {
                logits: contiguous(logits)?,
                feats: contiguous(descriptors)?,
                feature_dim: DESCRIPTOR_DIM,
                reliability: None,
                cells,
            };
            Ok(decode_cells(&outputs, &DECODING, mask_px, (width, height), top_k))
        })
    }
}

fn wrong_outputs(shapes: &[&[usize]], expected: &[&[usize]], (width, height): (usize, usize)) -> String {
    format!("outputs of shape {shapes:?} for a {width}×{height} input; expected {expected:?}")
}
