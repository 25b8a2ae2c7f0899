//! LightGlue (ICCV 2023) and its smaller XFeat variant LighterGlue, from the ONNX graph that
//! `scripts/models/export_lightglue.py` writes: two keypoint sets with descriptors in, the
//! last layer's log-assignment out.
//!
//! Around the graph, as LightGlue itself does: keypoints are normalised by their image's size
//! ((p − size / 2) / (max(width, height) / 2)) before they go in, and the matches are the
//! mutual best entries of the assignment whose probability exceeds a threshold.

use super::mutual_nn::{mutual_best, Pair};
use crate::onnx::{Graph, ModelStore};
use crate::VisionError;
use ndarray::{Array3, ArrayView2};
use opencv::core::Point2f;

/// One image's keypoints as LightGlue sees them.
#[derive(Debug, Clone, Copy)]
pub struct KeypointSet<'a> {
    /// Positions in image pixels.
    pub points: &'a [Point2f],
    /// The descriptors, row-major, one per point.
    pub descriptors: &'a [f32],
    /// Width and height of the image the points lie in.
    pub image_size: (i32, i32),
}

/// A loaded LightGlue graph.
pub struct LightGlue {
    graph: Graph,
    descriptor_dim: usize,
}

impl LightGlue {
    /// Loads `file` from `store`, a matcher of `descriptor_dim`-value descriptors, to run on
    /// `threads` CPU threads.
    pub fn load(store: &ModelStore, file: &str, descriptor_dim: usize, threads: usize) -> Result<Self, VisionError> {
        Ok(Self {
            graph: Graph::open(store, file, threads)?,
            descriptor_dim,
        })
    }

    /// The pairs of `a` and `b` that are each other's best match with a probability above
    /// `min_probability` (LightGlue's default is 0.1); [`Pair::score`] is that probability.
    pub fn match_sets(
        &mut self,
        a: &KeypointSet,
        b: &KeypointSet,
        min_probability: f32,
    ) -> Result<Vec<Pair>, VisionError> {
        let (m, n) = (a.points.len(), b.points.len());
        if m == 0 || n == 0 {
            return Ok(Vec::new());
        }
        let dim = self.descriptor_dim;
        if a.descriptors.len() != m * dim || b.descriptors.len() != n * dim {
            return Err(self.graph.error(format!(
                "descriptors of {} and {} values for {m} and {n} points of {dim} values",
                a.descriptors.len(),
                b.descriptors.len()
            )));
        }
        let keypoints0 = normalised_keypoints(a.points, a.image_size);
        let keypoints1 = normalised_keypoints(b.points, b.image_size);
        let descriptors0 =
            Array3::from_shape_vec((1, m, dim), a.descriptors.to_vec()).map_err(|e| self.graph.error(e))?;
        let descriptors1 =
            Array3::from_shape_vec((1, n, dim), b.descriptors.to_vec()).map_err(|e| self.graph.error(e))?;
        let inputs = [
            self.graph.tensor(&keypoints0)?,
            self.graph.tensor(&keypoints1)?,
            self.graph.tensor(&descriptors0)?,
            self.graph.tensor(&descriptors1)?,
        ];
        self.graph.run(inputs, |outputs| {
            let scores = outputs
                .first()
                .filter(|scores| scores.shape() == [1, m + 1, n + 1])
                .ok_or_else(|| {
                    let shapes: Vec<&[usize]> = outputs.iter().map(|o| o.shape()).collect();
                    format!(
                        "outputs of shapes {shapes:?} for {m} × {n} points; expected a log-assignment [1, {}, {}]",
                        m + 1,
                        n + 1
                    )
                })?;
            let scores = scores.to_shape((m + 1, n + 1)).map_err(|e| e.to_string())?;
            Ok(mutual_matches(scores.view(), min_probability))
        })
    }
}

/// Points as LightGlue's positional encoding expects them: centred on the image, divided by
/// half its longer side.
fn normalised_keypoints(points: &[Point2f], (width, height): (i32, i32)) -> Array3<f32> {
    let (shift_x, shift_y) = (width as f32 / 2.0, height as f32 / 2.0);
    let scale = (width.max(height) as f32 / 2.0).max(f32::MIN_POSITIVE);
    Array3::from_shape_fn((1, points.len(), 2), |(_, i, axis)| {
        if axis == 0 {
            (points[i].x - shift_x) / scale
        } else {
            (points[i].y - shift_y) / scale
        }
    })
}

/// The mutual best entries of a log-assignment ([M + 1, N + 1], the last row and column being
/// "unmatched", which are never chosen) whose probability exceeds `min_probability`.
fn mutual_matches(log_assignment: ArrayView2<f32>, min_probability: f32) -> Vec<Pair> {
    let (m, n) = (log_assignment.nrows() - 1, log_assignment.ncols() - 1);
    mutual_best(m, n, |i, j| log_assignment[(i, j)])
        .into_iter()
        .map(|pair| Pair {
            score: pair.score.exp(),
            ..pair
        })
        .filter(|pair| pair.score > min_probability)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn keypoints_are_centred_and_scaled_by_the_longer_side() {
        let points = [
            Point2f::new(0.0, 0.0),
            Point2f::new(640.0, 480.0),
            Point2f::new(320.0, 240.0),
        ];
        let normalised = normalised_keypoints(&points, (640, 480));
        assert_eq!(normalised.shape(), [1, 3, 2]);
        assert_eq!(
            normalised.as_slice().expect("contiguous"),
            [-1.0, -0.75, 1.0, 0.75, 0.0, 0.0]
        );
    }

    #[test]
    fn only_mutual_best_entries_above_the_threshold_match() {
        let p = |probability: f32| probability.ln();
        // Row 0's best is column 1, whose best is row 0: a match. Row 1's best is column 1
        // too, which prefers row 0. Row 2 and column 0 are best with each other but at 0.05.
        // The "unmatched" column beats everything in row 1 and is still never chosen.
        let scores = array![
            [p(0.01), p(0.8), p(0.01), p(0.1)],
            [p(0.02), p(0.3), p(0.01), p(0.9)],
            [p(0.05), p(0.01), p(0.01), p(0.5)],
            [p(0.5), p(0.5), p(0.5), 0.0],
        ];
        let matches = mutual_matches(scores.view(), 0.1);
        assert_eq!(matches.len(), 1);
        assert_eq!((matches[0].a, matches[0].b), (0, 1));
        assert!((matches[0].score - 0.8).abs() < 1e-6);
        assert_eq!(mutual_matches(scores.view(), 0.01).len(), 2);
    }
}
