//! Mutual nearest neighbours of L2-normalised descriptors by cosine similarity: `i` of `a` and
//! `j` of `b` are paired when each is the other's most similar.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use multiversion::multiversion;
use ndarray::ArrayView2;
use rayon::prelude::*;
use std::ops::Range;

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

/// Descriptors of `b` whose similarities to all of `a` are computed and scanned together: a
/// block of the table (4 MB for a fragment's 1024 points) stays in cache from product to scan.
const BLOCK: usize = 1024;

/// The mutual nearest neighbours between `a` and each group (descriptor indices) of `b`
/// (row-major, `dim` values per descriptor), with a similarity of at least `min_similarity`,
/// in the order of `a`. Each group is matched on its own, so that one group's descriptors do
/// not take mutual matches from another's; each pair's `b` indexes all of `b`. A group
/// reaching past `b`'s whole descriptors is cut there.
///
/// The similarities are matrix products of all of `a` against blocks of a group, read in place
/// from both descriptor lists and scanned block by block (one block's memory serves all the
/// groups a thread matches). The products are faer's: OpenCV's `gemm` goes to Debian's
/// reference BLAS (it took half of `xfeat-mnn`'s time), and faer is about twice as fast as
/// ndarray's `matrixmultiply`. The groups are matched in parallel on rayon's threads, each
/// product on one: threading one product gained little, matching groups side by side halves
/// the time on 2 cores (product and scan both).
pub fn mutual_nearest(
    a: &[f32],
    b: &[f32],
    dim: usize,
    groups: &[Range<usize>],
    min_similarity: f32,
) -> Vec<Vec<Pair>> {
    let (Some(count_a), Some(count_b)) = (whole_descriptors(a, dim), whole_descriptors(b, dim)) else {
        return groups.iter().map(|_| Vec::new()).collect();
    };
    let rows_a = MatRef::from_row_major_slice(&a[..count_a * dim], count_a, dim);
    let widest = groups.iter().map(|group| group.len()).max().unwrap_or(0);
    let new_block = || Mat::<f32>::zeros(count_a, BLOCK.min(widest).min(count_b));
    groups
        .par_iter()
        .map_init(new_block, |block, group| {
            let group = group.start.min(count_b)..group.end.min(count_b);
            let mut pairs: Vec<Pair> = best_of_group(rows_a, &b[..count_b * dim], group.clone(), block)
                .mutual_pairs()
                .into_iter()
                .filter(|pair| pair.score >= min_similarity)
                .map(|pair| Pair {
                    a: pair.b,
                    b: group.start + pair.a,
                    score: pair.score,
                })
                .collect();
            pairs.sort_by_key(|pair| pair.a);
            pairs
        })
        .collect()
}

/// The best entries of the similarity table between `group` of the descriptors `b` (rows,
/// `rows_a`'s width each) and all of `rows_a` (columns), computed a block of the group at a
/// time in `block`; column k of a block holds one descriptor of `b` against all of `a`,
/// scanned as a row of the table. The block may be wider than needed.
fn best_of_group(rows_a: MatRef<'_, f32>, b: &[f32], group: Range<usize>, block: &mut Mat<f32>) -> BestScan {
    let dim = rows_a.ncols();
    let mut scan = BestScan::new(rows_a.nrows());
    for first in group.clone().step_by(BLOCK) {
        let columns = BLOCK.min(group.end - first);
        let rows_b = MatRef::from_row_major_slice(&b[first * dim..(first + columns) * dim], columns, dim);
        matmul(
            block.as_mut().subcols_mut(0, columns),
            Accum::Replace,
            rows_a,
            rows_b.transpose(),
            1.0,
            Par::Seq,
        );
        for k in 0..columns {
            scan.add_row(block.col_as_slice(k));
        }
    }
    scan
}

/// How many whole descriptors of `dim` values `values` holds; `None` when not one.
fn whole_descriptors(values: &[f32], dim: usize) -> Option<usize> {
    values.len().checked_div(dim).filter(|&count| count > 0)
}

/// The pairs (i, j) of a score table where entry (i, j) is the highest of both row i and
/// column j (the first such on ties), with that score.
pub fn mutual_best(table: ArrayView2<'_, f32>) -> Vec<Pair> {
    let mut scan = BestScan::new(table.ncols());
    for row in table.rows() {
        match row.as_slice() {
            Some(values) => scan.add_row(values),
            None => scan.add_row(&row.to_vec()),
        }
    }
    scan.mutual_pairs()
}

/// Lanes of the vectorised maxima.
const LANES: usize = 16;

/// The best entries of a score table read one row at a time: each row's first highest entry,
/// and each column's highest value so far with the first row that has it.
struct BestScan {
    row_best: Vec<(usize, f32)>,
    column_highest: Vec<f32>,
    column_first_row: Vec<u32>,
}

impl BestScan {
    fn new(columns: usize) -> Self {
        Self {
            row_best: Vec::new(),
            column_highest: vec![f32::NEG_INFINITY; columns],
            column_first_row: vec![u32::MAX; columns],
        }
    }

    /// Reads the next row.
    fn add_row(&mut self, values: &[f32]) {
        let row = self.row_best.len() as u32;
        let best = scan_row(values, row, &mut self.column_highest, &mut self.column_first_row);
        self.row_best.push(best);
    }

    /// The rows whose best column has them as its first highest row.
    fn mutual_pairs(self) -> Vec<Pair> {
        self.row_best
            .into_iter()
            .enumerate()
            .filter(|&(i, (j, _))| j != usize::MAX && self.column_first_row[j] as usize == i)
            .map(|(i, (j, score))| Pair { a: i, b: j, score })
            .collect()
    }
}

/// Folds row `row` of a score table into each column's highest value and first row that has
/// it, and gives the row's first highest entry (column, value; `usize::MAX` when none). The
/// maxima are taken lane by lane, with selects rather than branches, so that the compiler
/// turns them into vector instructions; it is compiled for each SIMD level (AVX-512, AVX2...)
/// and the CPU's best is picked at run time.
#[multiversion(targets = "simd")]
fn scan_row(values: &[f32], row: u32, column_highest: &mut [f32], column_first_row: &mut [u32]) -> (usize, f32) {
    let mut lanes = [f32::NEG_INFINITY; LANES];
    let whole = values.len() / LANES * LANES;
    for ((chunk, highest), first_row) in values
        .chunks_exact(LANES)
        .zip(column_highest.chunks_exact_mut(LANES))
        .zip(column_first_row.chunks_exact_mut(LANES))
    {
        // Fixed-size copies: the compiler keeps them in vector registers.
        let chunk: [f32; LANES] = chunk.try_into().unwrap_or([f32::NEG_INFINITY; LANES]);
        let mut high: [f32; LANES] = (&*highest).try_into().unwrap_or([f32::NEG_INFINITY; LANES]);
        let mut first: [u32; LANES] = (&*first_row).try_into().unwrap_or([u32::MAX; LANES]);
        for k in 0..LANES {
            let value = chunk[k];
            let higher = value > high[k];
            high[k] = if higher { value } else { high[k] };
            first[k] = if higher { row } else { first[k] };
            lanes[k] = if value > lanes[k] { value } else { lanes[k] };
        }
        highest.copy_from_slice(&high);
        first_row.copy_from_slice(&first);
    }
    for ((&value, highest), first_row) in values[whole..]
        .iter()
        .zip(&mut column_highest[whole..])
        .zip(&mut column_first_row[whole..])
    {
        if value > *highest {
            *highest = value;
            *first_row = row;
        }
        lanes[0] = if value > lanes[0] { value } else { lanes[0] };
    }
    let row_highest = lanes
        .into_iter()
        .fold(f32::NEG_INFINITY, |a, b| if b > a { b } else { a });
    if row_highest == f32::NEG_INFINITY {
        return (usize::MAX, row_highest);
    }
    // The first chunk holding the highest value, compared a whole chunk at a time.
    let chunk = values[..whole]
        .chunks_exact(LANES)
        .position(|chunk| chunk.iter().fold(false, |any, &value| any | (value == row_highest)))
        .unwrap_or(whole / LANES);
    let first_at = values[chunk * LANES..]
        .iter()
        .position(|&value| value == row_highest)
        .map_or(usize::MAX, |k| chunk * LANES + k);
    (first_at, row_highest)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{array, Array2};

    /// The mutual nearest neighbours of `a` against all of `b`, as one group.
    fn against_all(a: &[f32], b: &[f32], dim: usize, min_similarity: f32) -> Vec<Pair> {
        let whole = 0..b.len() / dim;
        mutual_nearest(a, b, dim, std::slice::from_ref(&whole), min_similarity).concat()
    }

    /// The definition, one entry at a time: the first best of each row and of each column.
    fn plain_mutual_best(rows: usize, columns: usize, score: impl Fn(usize, usize) -> f32) -> Vec<Pair> {
        let best_of = |count: usize, value: &dyn Fn(usize) -> f32| {
            (0..count).fold((usize::MAX, f32::NEG_INFINITY), |best, k| {
                if value(k) > best.1 {
                    (k, value(k))
                } else {
                    best
                }
            })
        };
        (0..rows)
            .filter_map(|i| {
                let (j, value) = best_of(columns, &|j| score(i, j));
                (j != usize::MAX && best_of(rows, &|k| score(k, j)).0 == i).then_some(Pair {
                    a: i,
                    b: j,
                    score: value,
                })
            })
            .collect()
    }

    #[test]
    fn ties_go_to_the_first_row_and_column() {
        // Row 0 ties between columns 0 and 2; column 0 ties between rows 0 and 1.
        let table = array![[0.9, 0.1, 0.9], [0.9, 0.2, 0.3], [0.1, 0.5, 0.4]];
        let pairs = mutual_best(table.view());
        let expected = plain_mutual_best(3, 3, |i, j| table[(i, j)]);
        assert_eq!(pairs, expected);
        assert_eq!(pairs.iter().map(|p| (p.a, p.b)).collect::<Vec<_>>(), [(0, 0), (2, 1)]);
    }

    #[test]
    fn ties_across_vector_lanes_go_to_the_first_column() {
        // 40 columns: two whole 16-lane chunks and a remainder. Row 0 ties at columns 5, 21
        // and 37 (the same lane of each chunk, and the remainder), row 1 at 14 and 30, row 2
        // at 17 and 33 (different lanes, second chunk and remainder).
        let mut table = Array2::<f32>::from_elem((3, 40), 0.1);
        for (row, columns) in [(0, &[5, 21, 37][..]), (1, &[14, 30]), (2, &[17, 33])] {
            for &column in columns {
                table[(row, column)] = 0.9;
            }
        }
        let pairs = mutual_best(table.view());
        assert_eq!(pairs, plain_mutual_best(3, 40, |i, j| table[(i, j)]));
        assert_eq!(
            pairs.iter().map(|p| (p.a, p.b)).collect::<Vec<_>>(),
            [(0, 5), (1, 14), (2, 17)]
        );
    }

    #[test]
    fn each_group_is_matched_on_its_own_with_indices_into_the_whole() {
        let a = [1.0, 0.0, 0.0, 1.0];
        // b0 and b2 are both a0's direction; b1 and b3 a1's.
        let b = [1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0];
        let together = against_all(&a, &b, 2, 0.5);
        assert_eq!(
            together.iter().map(|p| (p.a, p.b)).collect::<Vec<_>>(),
            [(0, 0), (1, 1)]
        );
        let groups = mutual_nearest(&a, &b, 2, &[0..2, 2..4], 0.5);
        let indices: Vec<Vec<(usize, usize)>> = groups
            .iter()
            .map(|pairs| pairs.iter().map(|p| (p.a, p.b)).collect())
            .collect();
        assert_eq!(indices, [vec![(0, 0), (1, 1)], vec![(0, 2), (1, 3)]]);
    }

    #[test]
    fn only_mutual_best_matches_above_the_floor_are_paired() {
        let a = [1.0, 0.0, 0.0, 1.0, 0.6, 0.8];
        let b = [0.0, 1.0, 1.0, 0.0];
        let pairs = against_all(&a, &b, 2, 0.5);
        // a0 ↔ b1 and a1 ↔ b0 are mutual; a2's best is b0, which prefers a1.
        assert_eq!(pairs.iter().map(|p| (p.a, p.b)).collect::<Vec<_>>(), [(0, 1), (1, 0)]);
        assert!(against_all(&a, &b, 2, 1.01).is_empty());
    }

    /// `count` random unit descriptors of `dim` values, row-major.
    fn random_unit_descriptors(rng: &mut impl rand::Rng, count: usize, dim: usize) -> Vec<f32> {
        let mut values: Vec<f32> = (0..count * dim).map(|_| rng.gen_range(-1.0..1.0)).collect();
        for row in values.chunks_mut(dim) {
            let norm = row.iter().map(|v| v * v).sum::<f32>().sqrt();
            row.iter_mut().for_each(|v| *v /= norm);
        }
        values
    }

    #[test]
    fn groups_matched_together_pair_as_each_matched_alone() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let dim = 64;
        let a = random_unit_descriptors(&mut rng, 200, dim);
        let b = random_unit_descriptors(&mut rng, 6000, dim);
        // More groups than threads, of different sizes, one of several blocks, one past the end.
        let groups = [0..1500, 1500..1600, 1600..4200, 4200..5000, 5000..6000, 5900..7000];
        let together = mutual_nearest(&a, &b, dim, &groups, 0.2);
        assert_eq!(together.len(), groups.len());
        for (group, pairs) in groups.iter().zip(&together) {
            let end = group.end.min(6000);
            let alone: Vec<Pair> = against_all(&a, &b[group.start * dim..end * dim], dim, 0.2)
                .into_iter()
                .map(|pair| Pair {
                    b: group.start + pair.b,
                    ..pair
                })
                .collect();
            assert!(!alone.is_empty(), "group {group:?} has mutual pairs");
            assert_eq!(pairs, &alone, "group {group:?}");
        }
    }

    #[test]
    fn pairs_of_many_descriptors_are_those_of_the_plain_dot_products() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let dim = 64;
        let a = random_unit_descriptors(&mut rng, 300, dim);
        let b = random_unit_descriptors(&mut rng, 700, dim);
        let plain = plain_mutual_best(300, 700, |i, j| {
            a[i * dim..(i + 1) * dim]
                .iter()
                .zip(&b[j * dim..(j + 1) * dim])
                .map(|(x, y)| x * y)
                .sum()
        });
        let pairs = against_all(&a, &b, dim, -1.0);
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
