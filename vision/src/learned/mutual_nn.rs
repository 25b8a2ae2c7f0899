//! Mutual nearest neighbours of L2-normalised descriptors by cosine similarity: `i` of `a` and
//! `j` of `b` are paired when each is the other's most similar.

use crate::VisionError;
use opencv::core::{self, Mat};
use opencv::prelude::*;

/// One pair: indices into `a` and `b`, and how strongly they match.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    /// Index into the first set.
    pub a: usize,
    /// Index into the second set.
    pub b: usize,
    /// The matcher's confidence in the pair: the descriptors' cosine similarity here, the match
    /// probability for [`super::lightglue`].
    pub score: f32,
}

/// The mutual nearest neighbours between `a` and `b` (row-major, `dim` values per descriptor)
/// with a similarity of at least `min_similarity`. The similarities are one matrix product
/// (OpenCV's `gemm`).
pub fn mutual_nearest(a: &[f32], b: &[f32], dim: usize, min_similarity: f32) -> Result<Vec<Pair>, VisionError> {
    if dim == 0 || a.len() < dim || b.len() < dim {
        return Ok(Vec::new());
    }
    let (count_a, count_b) = (a.len() / dim, b.len() / dim);
    let (flat_a, flat_b) = (
        Mat::from_slice(&a[..count_a * dim])?,
        Mat::from_slice(&b[..count_b * dim])?,
    );
    let rows_a = flat_a.reshape(1, count_a as i32)?;
    let rows_b = flat_b.reshape(1, count_b as i32)?;
    let mut similarity = Mat::default();
    core::gemm(
        &rows_a,
        &rows_b,
        1.0,
        &core::no_array(),
        0.0,
        &mut similarity,
        core::GEMM_2_T,
    )?;
    let table = similarity.data_typed::<f32>()?;
    Ok(mutual_best(count_a, count_b, |i, j| table[i * count_b + j])
        .into_iter()
        .filter(|pair| pair.score >= min_similarity)
        .collect())
}

/// The pairs (i, j) of a `rows` × `columns` score table where `score(i, j)` is the highest of
/// both row i and column j (the first such on ties), with that score.
pub fn mutual_best(rows: usize, columns: usize, score: impl Fn(usize, usize) -> f32) -> Vec<Pair> {
    let mut best_of_row = vec![(usize::MAX, f32::NEG_INFINITY); rows];
    let mut best_of_column = vec![(usize::MAX, f32::NEG_INFINITY); columns];
    for (i, row_best) in best_of_row.iter_mut().enumerate() {
        for (j, column_best) in best_of_column.iter_mut().enumerate() {
            let value = score(i, j);
            if value > row_best.1 {
                *row_best = (j, value);
            }
            if value > column_best.1 {
                *column_best = (i, value);
            }
        }
    }
    best_of_row
        .iter()
        .enumerate()
        .filter(|&(i, &(j, _))| j != usize::MAX && best_of_column[j].0 == i)
        .map(|(i, &(j, score))| Pair { a: i, b: j, score })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_mutual_best_matches_above_the_floor_are_paired() {
        let a = [1.0, 0.0, 0.0, 1.0, 0.6, 0.8];
        let b = [0.0, 1.0, 1.0, 0.0];
        let pairs = mutual_nearest(&a, &b, 2, 0.5).expect("pairs");
        // a0 ↔ b1 and a1 ↔ b0 are mutual; a2's best is b0, which prefers a1.
        assert_eq!(pairs.iter().map(|p| (p.a, p.b)).collect::<Vec<_>>(), [(0, 1), (1, 0)]);
        assert!(mutual_nearest(&a, &b, 2, 1.01).expect("pairs").is_empty());
    }
}
