//! Background removal with U²-Net or U²-NetP (the salient-object networks that REMBG ships as
//! ONNX): the frame is resized to the network's 320×320 input, normalised as REMBG does (divided
//! by its maximum, then ImageNet mean and deviation per RGB channel), and the first output (the
//! fused saliency map) is stretched to [0, 1] and resized back to the frame.

use crate::onnx::{Graph, ModelStore};
use crate::VisionError;
use ndarray::Array4;
use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// The networks' input side in pixels.
const INPUT_SIDE: i32 = 320;
const MEAN: [f32; 3] = [0.485, 0.456, 0.406];
const STD: [f32; 3] = [0.229, 0.224, 0.225];

/// Which of REMBG's two networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum U2NetModel {
    /// U²-Net, 176 MB, the more accurate.
    Full,
    /// U²-NetP, 4.6 MB, the fast one.
    Small,
    /// U²-NetP with 8-bit weights and activations (`scripts/models/quantize_u2net.py`).
    SmallInt8,
}

impl U2NetModel {
    /// The file in the model store.
    pub fn file_name(self) -> &'static str {
        match self {
            Self::Full => "u2net.onnx",
            Self::Small => "u2netp.onnx",
            Self::SmallInt8 => "u2netp-int8.onnx",
        }
    }
}

/// A loaded saliency network.
pub struct U2Net {
    graph: Graph,
}

impl U2Net {
    /// Loads `model` from `store`, to run on `threads` CPU threads.
    pub fn load(model: U2NetModel, store: &ModelStore, threads: usize) -> Result<Self, VisionError> {
        Ok(Self {
            graph: Graph::open(store, model.file_name(), threads)?,
        })
    }

    /// The foreground probability of every pixel of `image` (BGR `CV_8UC3`), `CV_32FC1` in
    /// [0, 1], at the image's size.
    pub fn foreground(&mut self, image: &Mat) -> Result<Mat, VisionError> {
        let input = network_input(image)?;
        let values: Vec<f32> = self.graph.run_image(&input, |outputs| match outputs.first() {
            Some(saliency) => Ok(saliency.iter().copied().collect()),
            None => Err("the network has no output".to_string()),
        })?;
        if values.len() != (INPUT_SIDE * INPUT_SIDE) as usize {
            return Err(VisionError::Segment {
                problem: format!("the network returned {} values, expected 320×320", values.len()),
            });
        }
        let (low, high) = values.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
        let range = (high - low).max(f32::EPSILON);
        let stretched: Vec<f32> = values.iter().map(|v| (v - low) / range).collect();
        let small = Mat::new_rows_cols_with_data(INPUT_SIDE, INPUT_SIDE, &stretched)?;
        let mut full = Mat::default();
        imgproc::resize(
            &small,
            &mut full,
            Size::new(image.cols(), image.rows()),
            0.0,
            0.0,
            imgproc::INTER_LINEAR,
        )?;
        Ok(full)
    }
}

/// The 1×3×320×320 input tensor of `image`.
fn network_input(image: &Mat) -> Result<Array4<f32>, VisionError> {
    let mut small = Mat::default();
    imgproc::resize(
        image,
        &mut small,
        Size::new(INPUT_SIDE, INPUT_SIDE),
        0.0,
        0.0,
        imgproc::INTER_AREA,
    )?;
    let bytes = small.data_bytes()?;
    let peak = f32::from(bytes.iter().copied().max().unwrap_or(1).max(1));
    let side = INPUT_SIDE as usize;
    let mut input = Array4::<f32>::zeros((1, 3, side, side));
    for y in 0..side {
        for x in 0..side {
            let pixel = &bytes[3 * (y * side + x)..3 * (y * side + x) + 3];
            // OpenCV stores BGR; the network takes RGB.
            for channel in 0..3 {
                let value = f32::from(pixel[2 - channel]) / peak;
                input[[0, channel, y, x]] = (value - MEAN[channel]) / STD[channel];
            }
        }
    }
    Ok(input)
}
