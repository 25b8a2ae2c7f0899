//! The learned matchers that score every pair of two keypoint sets at once, from ONNX graphs
//! that end in a log-assignment [1, M + 1, N + 1] (the last row and column "unmatched"):
//! - LightGlue (ICCV 2023) and its smaller XFeat variant LighterGlue, from
//!   `scripts/models/export_lightglue.py`: keypoints and descriptors in;
//! - SuperGlue (CVPR 2020), from the contract of `scripts/models/export_superglue.py`:
//!   keypoints, detection scores and descriptors in, Sinkhorn's transport plan out. No registry
//!   has its weights; the set-up exports the architecture with random weights for the tests.
//!
//! Around the graph, as each matcher itself does: keypoints are normalised by their image's
//! size before they go in (LightGlue: (p − size / 2) / (max(width, height) / 2); SuperGlue:
//! (p − size / 2) / (0.7 · max(width, height))), and the matches are the mutual best entries of
//! the assignment whose probability exceeds a threshold.

use super::mutual_nn::{mutual_best, Pair};
use crate::onnx::{Graph, ModelStore};
use crate::VisionError;
use ndarray::{s, Array2, Array3, ArrayView2};
use opencv::core::Point2f;

/// One image's keypoints as a matcher sees them.
#[derive(Debug, Clone, Copy)]
pub struct KeypointSet<'a> {
    /// Positions in image pixels.
    pub points: &'a [Point2f],
    /// The detector's score of each point (SuperGlue's input; LightGlue ignores them).
    pub scores: &'a [f32],
    /// The descriptors, row-major, one per point.
    pub descriptors: &'a [f32],
    /// Width and height of the image the points lie in.
    pub image_size: (i32, i32),
}

/// Which matcher's ONNX contract a graph follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GlueKind {
    /// Keypoints and descriptors in (`export_lightglue.py`).
    LightGlue,
    /// Keypoints, scores and descriptors in (`export_superglue.py`).
    SuperGlue,
}

impl GlueKind {
    /// The matcher's own least match probability: LightGlue's filter threshold, SuperGlue's
    /// match threshold.
    pub fn default_min_probability(self) -> f32 {
        match self {
            GlueKind::LightGlue => 0.1,
            GlueKind::SuperGlue => 0.2,
        }
    }

    /// The factor of the longer image side that keypoints are divided by once centred.
    fn normalising_factor(self) -> f32 {
        match self {
            GlueKind::LightGlue => 0.5,
            GlueKind::SuperGlue => 0.7,
        }
    }
}

/// A loaded matcher graph.
pub struct Glue {
    graph: Graph,
    kind: GlueKind,
    descriptor_dim: usize,
}

impl Glue {
    /// Loads `file` from `store`, a `kind` matcher of `descriptor_dim`-value descriptors, to run
    /// on `threads` CPU threads.
    pub fn load(
        store: &ModelStore,
        file: &str,
        kind: GlueKind,
        descriptor_dim: usize,
        threads: usize,
    ) -> Result<Self, VisionError> {
        Ok(Self {
            graph: Graph::open(store, file, threads)?,
            kind,
            descriptor_dim,
        })
    }

    /// The pairs of `a` and `b` that are each other's best match with a probability above
    /// `min_probability` ([`GlueKind::default_min_probability`] is the matcher's own);
    /// [`Pair::score`] is that probability.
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
        if self.kind == GlueKind::SuperGlue && (a.scores.len() != m || b.scores.len() != n) {
            return Err(self.graph.error(format!(
                "{} and {} scores for {m} and {n} points",
                a.scores.len(),
                b.scores.len()
            )));
        }
        let factor = self.kind.normalising_factor();
        let keypoints0 = normalised_keypoints(a.points, a.image_size, factor);
        let keypoints1 = normalised_keypoints(b.points, b.image_size, factor);
        let descriptors0 =
            Array3::from_shape_vec((1, m, dim), a.descriptors.to_vec()).map_err(|e| self.graph.error(e))?;
        let descriptors1 =
            Array3::from_shape_vec((1, n, dim), b.descriptors.to_vec()).map_err(|e| self.graph.error(e))?;
        let read = |outputs: &[ndarray::ArrayViewD<'_, f32>]| {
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
        };
        match self.kind {
            GlueKind::LightGlue => {
                let inputs = [
                    self.graph.tensor(&keypoints0)?,
                    self.graph.tensor(&keypoints1)?,
                    self.graph.tensor(&descriptors0)?,
                    self.graph.tensor(&descriptors1)?,
                ];
                self.graph.run(inputs, read)
            }
            GlueKind::SuperGlue => {
                let scores0 = Array2::from_shape_vec((1, m), a.scores.to_vec()).map_err(|e| self.graph.error(e))?;
                let scores1 = Array2::from_shape_vec((1, n), b.scores.to_vec()).map_err(|e| self.graph.error(e))?;
                let inputs = [
                    self.graph.tensor(&keypoints0)?,
                    self.graph.tensor(&keypoints1)?,
                    self.graph.tensor(&scores0)?,
                    self.graph.tensor(&scores1)?,
                    self.graph.tensor(&descriptors0)?,
                    self.graph.tensor(&descriptors1)?,
                ];
                self.graph.run(inputs, read)
            }
        }
    }
}

/// Points as the matchers' keypoint encodings expect them: centred on the image, divided by
/// `factor` times its longer side.
fn normalised_keypoints(points: &[Point2f], (width, height): (i32, i32), factor: f32) -> Array3<f32> {
    let (shift_x, shift_y) = (width as f32 / 2.0, height as f32 / 2.0);
    let scale = (width.max(height) as f32 * factor).max(f32::MIN_POSITIVE);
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
    mutual_best(log_assignment.slice(s![..m, ..n]))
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
        let normalised = normalised_keypoints(&points, (640, 480), GlueKind::LightGlue.normalising_factor());
        assert_eq!(normalised.shape(), [1, 3, 2]);
        assert_eq!(
            normalised.as_slice().expect("contiguous"),
            [-1.0, -0.75, 1.0, 0.75, 0.0, 0.0]
        );
        let superglue = normalised_keypoints(&points, (640, 480), GlueKind::SuperGlue.normalising_factor());
        assert!(
            (superglue[(0, 1, 0)] - 320.0 / 448.0).abs() < 1e-6,
            "0.7 of the longer side"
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
