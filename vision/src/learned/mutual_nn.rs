//! Mutual nearest neighbours of L2-normalised descriptors by cosine similarity: `i` of `a` and
//! `j` of `b` are paired when each is the other's most similar.

use ndarray::Array2;

/// One pair: indices into `a` and `b`, and how strongly they match.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    /// Index into the first set.
    pub a: usize,
    /// Index into the second set.
    pub b: usize,
    /// The matcher's confidence in the pair: the descriptors' cosine similarity here, the match
    /// probability for [`super::glue`].
    pub score: f32,
}

/// The mutual nearest neighbours between `a` and `b` (row-major, `dim` values per descriptor)
/// with a similarity of at least `min_similarity`. The similarities are one matrix product
/// (ndarray's, on `matrixmultiply`'s SIMD kernels: OpenCV's `gemm` goes to Debian's reference
/// BLAS, which took half of `xfeat-mnn`'s time).
pub fn mutual_nearest(a: &[f32], b: &[f32], dim: usize, min_similarity: f32) -> Vec<Pair> {
    if dim == 0 || a.len() < dim || b.len() < dim {
        return Vec::new();
    }
    let (count_a, count_b) = (a.len() / dim, b.len() / dim);
    let (rows_a, rows_b) = (descriptor_rows(a, count_a, dim), descriptor_rows(b, count_b, dim));
    let similarity = rows_a.dot(&rows_b.t());
    mutual_best(count_a, count_b, |i, j| similarity[(i, j)])
        .into_iter()
        .filter(|pair| pair.score >= min_similarity)
        .collect()
}

/// The first `count` descriptors of `dim` values as the rows of a matrix.
fn descriptor_rows(values: &[f32], count: usize, dim: usize) -> Array2<f32> {
    Array2::from_shape_fn((count, dim), |(row, column)| values[row * dim + column])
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
        let pairs = mutual_nearest(&a, &b, 2, 0.5);
        // a0 ↔ b1 and a1 ↔ b0 are mutual; a2's best is b0, which prefers a1.
        assert_eq!(pairs.iter().map(|p| (p.a, p.b)).collect::<Vec<_>>(), [(0, 1), (1, 0)]);
        assert!(mutual_nearest(&a, &b, 2, 1.01).is_empty());
    }

    #[test]
    fn pairs_of_many_descriptors_are_those_of_the_plain_dot_products() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let dim = 64;
        let mut unit = |count: usize| -> Vec<f32> {
            let mut values: Vec<f32> = (0..count * dim).map(|_| rng.gen_range(-1.0..1.0)).collect();
            for row in values.chunks_mut(dim) {
                let norm = row.iter().map(|v| v * v).sum::<f32>().sqrt();
                row.iter_mut().for_each(|v| *v /= norm);
            }
            values
        };
        let (a, b) = (unit(300), unit(700));
        let plain = mutual_best(300, 700, |i, j| {
            a[i * dim..(i + 1) * dim]
                .iter()
                .zip(&b[j * dim..(j + 1) * dim])
                .map(|(x, y)| x * y)
                .sum()
        });
        let pairs = mutual_nearest(&a, &b, dim, -1.0);
        assert!(
            pairs.len() > 50,
            "random sets still have mutual pairs, got {}",
            pairs.len()
        );
        assert_eq!(
            pairs.iter().map(|p| (p.a, p.b)).collect::<Vec<_>>(),
            plain.iter().map(|p| (p.a, p.b)).collect::<Vec<_>>()
        );
        for (pair, expected) in pairs.iter().zip(&plain) {
            assert!((pair.score - expected.score).abs() < 1e-5);
        }
    }
}
