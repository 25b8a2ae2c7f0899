//! One page torn into fragments that tile it: every pixel of the page belongs to exactly one
//! fragment, as when a sheet is torn rather than cut out piece by piece.
//!
//! The tear lines are the borders of a Voronoi partition of seeds spread over the page
//! (best-candidate sampling, so pieces are of similar size), seen through a smooth random
//! warp of the page (fractal noise, strongest at the scale of a piece, rougher and weaker
//! below), which bends and frays them. A piece keeps only its largest connected part; the
//! islands the warp leaves are given to the piece beside them.

use folio_core::Similarity2;
use folio_eval::noise::fractal_noise;
use opencv::core::{Mat, Rect, Scalar, CV_32SC1, CV_8UC1, CV_8UC3, CV_8UC4};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Most pieces a page may be torn into.
pub const MAX_PIECES: usize = 60;

/// Transparent margin around each piece's bounding box, pixels.
pub const PIECE_MARGIN_PX: i32 = 4;

/// Candidates drawn for each seed; the one farthest from the seeds so far is kept.
const SEED_CANDIDATES: usize = 30;

/// Warp amplitude as a fraction of the seeds' typical spacing.
const WARP_FRACTION: f64 = 0.16;

/// Octaves of the warp: from the piece's scale down to a few pixels.
const WARP_OCTAVES: u32 = 6;

/// One piece of the page.
#[derive(Debug)]
pub struct PagePiece {
    /// BGRA `CV_8UC4`: the piece's bounding box plus [`PIECE_MARGIN_PX`]; alpha 255 on the
    /// paper, 0 (colour 0) around it.
    pub bgra: Mat,
    /// Piece pixels to page pixels (a translation: the crop offset).
    pub page_t_piece: Similarity2,
    /// Paper pixels.
    pub area_px: usize,
}

/// Why a page cannot be torn.
#[derive(Debug, thiserror::Error)]
pub enum PageError {
    /// The page is not an 8-bit BGR image.
    #[error("the page must be an 8-bit BGR image, got OpenCV type {0}")]
    NotBgr(i32),
    /// The count is out of range or the page too small for it.
    #[error("cannot tear a {width}x{height} px page into {count} pieces: {why}")]
    Count {
        /// Page width.
        width: i32,
        /// Page height.
        height: i32,
        /// Pieces asked for.
        count: usize,
        /// Why not.
        why: String,
    },
    /// OpenCV failed.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// Tears `page` (BGR) into `count` pieces, deterministically from `seed`; pieces come in the
/// order of their seeds.
pub fn tear_page(page: &Mat, count: usize, seed: u64) -> Result<Vec<PagePiece>, PageError> {
    if page.typ() != CV_8UC3 {
        return Err(PageError::NotBgr(page.typ()));
    }
    let (width, height) = (page.cols(), page.rows());
    let refuse = |why: String| PageError::Count {
        width,
        height,
        count,
        why,
    };
    if !(1..=MAX_PIECES).contains(&count) {
        return Err(refuse(format!("1 to {MAX_PIECES} pieces can be torn")));
    }
    let spacing = (f64::from(width) * f64::from(height) / count as f64).sqrt();
    if spacing < 40.0 {
        return Err(refuse(format!(
            "pieces would be about {spacing:.0} px across, at least 40 needed"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let seeds = spread_seeds(&mut rng, count, width, height);
    let labels = warped_voronoi(&mut rng, &seeds, width, height, spacing)?;
    let labels = keep_largest_parts(labels, count, width, height)?;
    (0..count).map(|k| cut_piece(page, &labels, k as i32)).collect()
}

/// `count` points over the page, each the farthest of [`SEED_CANDIDATES`] candidates from the
/// points before it.
fn spread_seeds(rng: &mut ChaCha8Rng, count: usize, width: i32, height: i32) -> Vec<[f64; 2]> {
    let mut seeds: Vec<[f64; 2]> = Vec::with_capacity(count);
    for _ in 0..count {
        let candidate = |rng: &mut ChaCha8Rng| {
            [
                rng.gen_range(0.0..f64::from(width)),
                rng.gen_range(0.0..f64::from(height)),
            ]
        };
        let distance = |p: &[f64; 2]| {
            seeds
                .iter()
                .map(|s| (s[0] - p[0]).hypot(s[1] - p[1]))
                .fold(f64::INFINITY, f64::min)
        };
        let best = (0..SEED_CANDIDATES)
            .map(|_| candidate(rng))
            .max_by(|a, b| distance(a).total_cmp(&distance(b)));
        seeds.extend(best);
    }
    seeds
}

/// For each pixel, the index of the seed nearest to the pixel's warped position.
fn warped_voronoi(
    rng: &mut ChaCha8Rng,
    seeds: &[[f64; 2]],
    width: i32,
    height: i32,
    spacing: f64,
) -> Result<Vec<i32>, PageError> {
    let warp_x = fractal_noise(width, height, spacing, WARP_OCTAVES, rng)?;
    let warp_y = fractal_noise(width, height, spacing, WARP_OCTAVES, rng)?;
    let (wx, wy) = (warp_x.data_typed::<f32>()?, warp_y.data_typed::<f32>()?);
    let amplitude = WARP_FRACTION * spacing;
    let mut labels = vec![0i32; wx.len()];
    for (i, label) in labels.iter_mut().enumerate() {
        let (x, y) = ((i % width as usize) as f64, (i / width as usize) as f64);
        let q = [x + amplitude * f64::from(wx[i]), y + amplitude * f64::from(wy[i])];
        let nearest = seeds
            .iter()
            .enumerate()
            .min_by(|(_, a), (_, b)| {
                let d = |s: &[f64; 2]| (s[0] - q[0]).powi(2) + (s[1] - q[1]).powi(2);
                d(a).total_cmp(&d(b))
            })
            .map_or(0, |(k, _)| k);
        *label = nearest as i32;
    }
    Ok(labels)
}

/// Keeps each label's largest connected part (8-connected) and hands the pixels of its other
/// parts to a neighbouring label, repeating until every pixel has one.
fn keep_largest_parts(mut labels: Vec<i32>, count: usize, width: i32, height: i32) -> Result<Vec<i32>, PageError> {
    const ORPHAN: i32 = -1;
    for k in 0..count as i32 {
        let mask_data: Vec<u8> = labels.iter().map(|&l| u8::from(l == k)).collect();
        let mask = Mat::new_rows_cols_with_data(height, width, &mask_data)?;
        let mut parts = Mat::default();
        let mut stats = Mat::default();
        let mut centroids = Mat::default();
        let found =
            imgproc::connected_components_with_stats(&mask, &mut parts, &mut stats, &mut centroids, 8, CV_32SC1)?;
        if found <= 2 {
            continue;
        }
        let largest = (1..found)
            .max_by_key(|&part| stats.at_2d::<i32>(part, imgproc::CC_STAT_AREA).copied().unwrap_or(0))
            .unwrap_or(1);
        for (label, part) in labels.iter_mut().zip(parts.data_typed::<i32>()?) {
            if *part != 0 && *part != largest {
                *label = ORPHAN;
            }
        }
    }
    let (w, h) = (width as usize, height as usize);
    while labels.contains(&ORPHAN) {
        let before = labels.clone();
        for i in (0..labels.len()).filter(|&i| before[i] == ORPHAN) {
            let (x, y) = (i % w, i / w);
            let neighbours = [
                (x > 0).then(|| i - 1),
                (x + 1 < w).then(|| i + 1),
                (y > 0).then(|| i - w),
                (y + 1 < h).then(|| i + w),
            ];
            if let Some(label) = neighbours
                .into_iter()
                .flatten()
                .map(|j| before[j])
                .find(|&l| l != ORPHAN)
            {
                labels[i] = label;
            }
        }
    }
    Ok(labels)
}

/// The BGRA cut-out of label `k`.
fn cut_piece(page: &Mat, labels: &[i32], k: i32) -> Result<PagePiece, PageError> {
    let width = page.cols();
    let mut mask = Mat::new_rows_cols_with_default(page.rows(), width, CV_8UC1, Scalar::all(0.0))?;
    let mut area_px = 0;
    for (value, &label) in mask.data_bytes_mut()?.iter_mut().zip(labels) {
        if label == k {
            *value = 255;
            area_px += 1;
        }
    }
    let bbox = imgproc::bounding_rect(&mask)?;
    let crop = Rect::new(
        bbox.x - PIECE_MARGIN_PX,
        bbox.y - PIECE_MARGIN_PX,
        bbox.width + 2 * PIECE_MARGIN_PX,
        bbox.height + 2 * PIECE_MARGIN_PX,
    );
    let mut bgra = Mat::new_rows_cols_with_default(crop.height, crop.width, CV_8UC4, Scalar::all(0.0))?;
    let page_rows = page.rows();
    for y in 0..crop.height {
        let page_y = crop.y + y;
        if !(0..page_rows).contains(&page_y) {
            continue;
        }
        for x in 0..crop.width {
            let page_x = crop.x + x;
            if !(0..width).contains(&page_x) || *mask.at_2d::<u8>(page_y, page_x)? == 0 {
                continue;
            }
            let colour = page.at_2d::<opencv::core::Vec3b>(page_y, page_x)?;
            *bgra.at_2d_mut::<opencv::core::Vec4b>(y, x)? =
                opencv::core::Vec4b::from([colour[0], colour[1], colour[2], 255]);
        }
    }
    Ok(PagePiece {
        bgra,
        page_t_piece: Similarity2::translation(f64::from(crop.x), f64::from(crop.y)),
        area_px,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn page() -> Mat {
        let mut page =
            Mat::new_rows_cols_with_default(600, 450, CV_8UC3, Scalar::new(230.0, 225.0, 220.0, 0.0)).unwrap();
        for y in (20..580).step_by(25) {
            imgproc::line(
                &mut page,
                opencv::core::Point::new(20, y),
                opencv::core::Point::new(430, y + 3),
                Scalar::new(40.0, 30.0, 20.0, 0.0),
                2,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        page
    }

    #[test]
    fn the_pieces_tile_the_page_each_in_one_part() {
        let page = page();
        let pieces = tear_page(&page, 10, 7).unwrap();
        assert_eq!(pieces.len(), 10);
        let mut cover = vec![0u8; 600 * 450];
        for piece in &pieces {
            let origin = piece.page_t_piece.apply(nalgebra::Point2::new(0.0, 0.0));
            let (ox, oy) = (origin.x.round() as i32, origin.y.round() as i32);
            let mut alpha = Mat::default();
            opencv::core::extract_channel(&piece.bgra, &mut alpha, 3).unwrap();
            let mut parts = Mat::default();
            let found = imgproc::connected_components(&alpha, &mut parts, 8, CV_32SC1).unwrap();
            assert_eq!(found, 2, "a piece is in one part");
            for y in 0..piece.bgra.rows() {
                for x in 0..piece.bgra.cols() {
                    if *alpha.at_2d::<u8>(y, x).unwrap() > 0 {
                        let (px, py) = (ox + x, oy + y);
                        cover[(py * 450 + px) as usize] += 1;
                        let colour = page.at_2d::<opencv::core::Vec3b>(py, px).unwrap();
                        let piece_colour = piece.bgra.at_2d::<opencv::core::Vec4b>(y, x).unwrap();
                        assert_eq!(colour[0], piece_colour[0]);
                    }
                }
            }
            let share = piece.area_px as f64 / (600.0 * 450.0);
            assert!((0.03..0.25).contains(&share), "piece of {share:.3} of the page");
        }
        assert!(cover.iter().all(|&c| c == 1), "every pixel in exactly one piece");
    }

    #[test]
    fn tear_lines_bend_where_straight_cuts_would_not() {
        // Straight cuts (a plain Voronoi partition) give convex pieces: solidity 1.
        let pieces = tear_page(&page(), 8, 3).unwrap();
        let solidity: Vec<f64> = pieces
            .iter()
            .map(|piece| {
                let mut alpha = Mat::default();
                opencv::core::extract_channel(&piece.bgra, &mut alpha, 3).unwrap();
                let mut contours = opencv::core::Vector::<opencv::core::Vector<opencv::core::Point>>::new();
                imgproc::find_contours(
                    &alpha,
                    &mut contours,
                    imgproc::RETR_EXTERNAL,
                    imgproc::CHAIN_APPROX_NONE,
                    opencv::core::Point::new(0, 0),
                )
                .unwrap();
                let contour = contours.get(0).unwrap();
                let mut hull = opencv::core::Vector::<opencv::core::Point>::new();
                imgproc::convex_hull(&contour, &mut hull, false, true).unwrap();
                imgproc::contour_area(&contour, false).unwrap() / imgproc::contour_area(&hull, false).unwrap()
            })
            .collect();
        let mean = solidity.iter().sum::<f64>() / solidity.len() as f64;
        assert!(mean < 0.97, "mean solidity {mean:.3}: {solidity:?}");
    }

    #[test]
    fn bad_counts_are_refused() {
        assert!(tear_page(&page(), 0, 1).is_err());
        assert!(tear_page(&page(), 61, 1).is_err());
        let gray = Mat::new_rows_cols_with_default(100, 100, CV_8UC1, Scalar::all(0.0)).unwrap();
        assert!(matches!(tear_page(&gray, 2, 1), Err(PageError::NotBgr(_))));
    }
}
