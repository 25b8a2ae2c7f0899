//! Laying the pieces apart in the detection area, as a person empties an envelope of
//! fragments onto the table: random positions and turns, none touching another.
//!
//! Pieces are laid largest first, each at the first of [`TRIES`] random poses where its
//! outline stays inside the area and at least [`GAP_M`] from every piece laid before; the
//! test is done on a millimetre grid of the area.

use crate::layout::TableRect;
use crate::world::WorldPiece;
use crate::WorkcellError;
use opencv::core::{self, Mat, Point, Scalar, Size, Vector, CV_8UC1};
use opencv::imgproc;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Poses tried per piece.
const TRIES: usize = 3000;

/// Table left between two pieces, metres: enough for segmentation to keep them apart.
pub const GAP_M: f64 = 0.008;

/// Grid cell, metres.
const CELL_M: f64 = 0.001;

/// The generator stream of the scatter (the seed's other streams tear and damage).
const SCATTER_STREAM: u64 = 7;

/// Centroid poses `[x, y, yaw]` (table frame) for `pieces`, in their order.
pub fn scatter(
    area: &TableRect,
    pieces: &[WorldPiece],
    metres_per_px: f64,
    seed: u64,
) -> Result<Vec<[f64; 3]>, WorkcellError> {
    let [w, h] = area.size();
    let grid = Size::new((w / CELL_M).round() as i32, (h / CELL_M).round() as i32);
    let mut occupied = Mat::new_rows_cols_with_default(grid.height, grid.width, CV_8UC1, Scalar::all(0.0))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(SCATTER_STREAM);
    let outlines = pieces
        .iter()
        .map(|piece| outline_m(piece, metres_per_px))
        .collect::<Result<Vec<_>, _>>()?;
    let mut order: Vec<usize> = (0..pieces.len()).collect();
    order.sort_by(|&a, &b| reach(&outlines[b]).total_cmp(&reach(&outlines[a])));
    let mut poses = vec![[0.0; 3]; pieces.len()];
    let gap_cells = (GAP_M / CELL_M).round() as i32;
    let gap = imgproc::get_structuring_element(
        imgproc::MORPH_ELLIPSE,
        Size::new(2 * gap_cells + 1, 2 * gap_cells + 1),
        Point::new(-1, -1),
    )?;
    for k in order {
        let outline = &outlines[k];
        let placed = (0..TRIES).find_map(|_| {
            let pose = [
                rng.gen_range(area.min[0]..area.max[0]),
                rng.gen_range(area.min[1]..area.max[1]),
                rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI),
            ];
            let cells = cells_of(outline, &pose, area);
            let inside = cells
                .iter()
                .all(|p| (1..grid.width - 1).contains(&p.x) && (1..grid.height - 1).contains(&p.y));
            if !inside {
                return None;
            }
            let footprint = fill(&cells, grid).ok()?;
            let mut overlap = Mat::default();
            core::bitwise_and(&footprint, &occupied, &mut overlap, &core::no_array()).ok()?;
            (core::count_non_zero(&overlap).ok()? == 0).then_some((pose, footprint))
        });
        let Some((pose, footprint)) = placed else {
            return Err(WorkcellError::Invalid(format!(
                "cannot lay {} pieces {:.0} mm apart in the {:.0} x {:.0} mm detection area: use fewer pieces or a smaller page",
                pieces.len(),
                GAP_M * 1e3,
                w * 1e3,
                h * 1e3
            )));
        };
        let mut grown = Mat::default();
        imgproc::dilate(
            &footprint,
            &mut grown,
            &gap,
            Point::new(-1, -1),
            1,
            core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )?;
        let mut union = Mat::default();
        core::bitwise_or(&occupied, &grown, &mut union, &core::no_array())?;
        occupied = union;
        poses[k] = pose;
    }
    Ok(poses)
}

/// The piece's outline around its centroid, metres, unturned.
fn outline_m(piece: &WorldPiece, metres_per_px: f64) -> Result<Vec<[f64; 2]>, WorkcellError> {
    let mut alpha = Mat::default();
    core::extract_channel(&piece.bgra, &mut alpha, 3)?;
    let mut paper = Mat::default();
    imgproc::threshold(&alpha, &mut paper, 0.0, 255.0, imgproc::THRESH_BINARY)?;
    let mut contours = Vector::<Vector<Point>>::new();
    imgproc::find_contours(
        &paper,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_SIMPLE,
        Point::new(0, 0),
    )?;
    let c = piece.centroid_px;
    // Burns can split a piece; the gap keeps every part clear of the others anyway.
    let largest = contours
        .iter()
        .max_by(|a, b| {
            let area = |c: &Vector<Point>| imgproc::contour_area(c, false).unwrap_or(0.0);
            area(a).total_cmp(&area(b))
        })
        .ok_or_else(|| WorkcellError::Invalid("a piece has no outline".into()))?;
    Ok(largest
        .iter()
        .map(|p| {
            [
                (f64::from(p.x) - c.x) * metres_per_px,
                (f64::from(p.y) - c.y) * metres_per_px,
            ]
        })
        .collect())
}

/// The farthest outline point from the centroid.
fn reach(outline: &[[f64; 2]]) -> f64 {
    outline.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max)
}

/// The outline turned and moved to `pose`, in grid cells of `area`.
fn cells_of(outline: &[[f64; 2]], pose: &[f64; 3], area: &TableRect) -> Vec<Point> {
    let (s, c) = pose[2].sin_cos();
    outline
        .iter()
        .map(|p| {
            let x = pose[0] + c * p[0] - s * p[1] - area.min[0];
            let y = pose[1] + s * p[0] + c * p[1] - area.min[1];
            Point::new((x / CELL_M).round() as i32, (y / CELL_M).round() as i32)
        })
        .collect()
}

/// The grid mask inside the outline.
fn fill(cells: &[Point], grid: Size) -> opencv::Result<Mat> {
    let mut mask = Mat::new_rows_cols_with_default(grid.height, grid.width, CV_8UC1, Scalar::all(0.0))?;
    let polygon = Vector::<Vector<Point>>::from_iter([Vector::<Point>::from_slice(cells)]);
    imgproc::fill_poly(
        &mut mask,
        &polygon,
        Scalar::all(255.0),
        imgproc::LINE_8,
        0,
        Point::new(0, 0),
    )?;
    Ok(mask)
}
