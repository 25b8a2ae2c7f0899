//! Mutual nearest neighbours of L2-normalised descriptors by cosine similarity: `i` of `a` and
//! `j` of `b` are paired when each is the other's most similar.

/// One pair: indices into `a` and `b`, and their cosine similarity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    /// Index into the first set.
    pub a: usize,
    /// Index into the second set.
    pub b: usize,
    /// Cosine similarity of the two descriptors.
    pub similarity: f32,
}

/// The mutual nearest neighbours between `a` and `b` (row-major, `dim` values per descriptor)
/// with a similarity of at least `min_similarity`.
pub fn mutual_nearest(a: &[f32], b: &[f32], dim: usize, min_similarity: f32) -> Vec<Pair> {
    if dim == 0 {
        return Vec::new();
    }
    let (count_a, count_b) = (a.len() / dim, b.len() / dim);
    let mut best_of_a = vec![(usize::MAX, f32::NEG_INFINITY); count_a];
    let mut best_of_b = vec![(usize::MAX, f32::NEG_INFINITY); count_b];
    for (i, da) in a.chunks_exact(dim).enumerate() {
        for (j, db) in b.chunks_exact(dim).enumerate() {
            let similarity: f32 = da.iter().zip(db).map(|(x, y)| x * y).sum();
            if similarity > best_of_a[i].1 {
                best_of_a[i] = (j, similarity);
            }
            if similarity > best_of_b[j].1 {
                best_of_b[j] = (i, similarity);
            }
        }
    }
    best_of_a
        .iter()
        .enumerate()
        .filter(|&(i, &(j, similarity))| j != usize::MAX && best_of_b[j].0 == i && similarity >= min_similarity)
        .map(|(i, &(j, similarity))| Pair { a: i, b: j, similarity })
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
}
