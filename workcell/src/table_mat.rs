//! The table as a picture: a wooden top, the ChArUco mat printed on white paper, and the felt
//! over its inner squares, drawn once at [`MAT_PX_PER_M`] in table coordinates.

use crate::layout::CellLayout;
use folio_calib::board::BoardSpec;
use folio_calib::CalibError;
use folio_eval::noise::fractal_noise;
use nalgebra::Matrix3;
use opencv::core::{self, Mat, Rect, Scalar, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Resolution of the table picture: finer than the camera's supersampled view of it.
pub const MAT_PX_PER_M: f64 = 5000.0;

/// Wood shown around the mat, metres.
const WOOD_BORDER_M: f64 = 0.10;

/// Felt colour (BGR) and the spread of its texture, gray levels.
const FELT_BGR: [f64; 3] = [72.0, 88.0, 78.0];
const FELT_SPREAD: f64 = 7.0;

/// Wood colour (BGR) and the spread of its grain.
const WOOD_BGR: [f64; 3] = [70.0, 115.0, 160.0];
const WOOD_SPREAD: f64 = 18.0;

/// The paper of the printed mat: white, a little warm.
const PAPER_BGR: [f64; 3] = [236.0, 240.0, 242.0];

/// The table's picture and where it lies.
pub struct TableMat {
    /// BGR `CV_8UC3`.
    pub image: Mat,
    /// Table metres (x, y) to picture pixels.
    pub image_h_table: Matrix3<f64>,
}

/// Draws the table of `layout`; `seed` drives the wood and felt textures.
pub fn draw_table(layout: &CellLayout, seed: u64) -> Result<TableMat, CalibError> {
    let spec = &layout.frame_board;
    let square_px = (spec.square_length_m * MAT_PX_PER_M).round() as u32;
    let board = spec.render(square_px, 0)?;
    let border_px = (WOOD_BORDER_M * MAT_PX_PER_M).round() as i32;
    let (width, height) = (board.cols() + 2 * border_px, board.rows() + 2 * border_px);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut image = textured(width, height, WOOD_BGR, WOOD_SPREAD, (4000.0, 120.0), &mut rng)?;
    let mut printed = Mat::default();
    imgproc::cvt_color(&board, &mut printed, imgproc::COLOR_GRAY2BGR, 0)?;
    let mut tinted = Mat::default();
    let paper = Scalar::new(PAPER_BGR[0] / 255.0, PAPER_BGR[1] / 255.0, PAPER_BGR[2] / 255.0, 0.0);
    core::multiply(&printed, &paper, &mut tinted, 1.0, -1)?;
    let mut mat_area = Mat::roi_mut(&mut image, Rect::new(border_px, border_px, board.cols(), board.rows()))?;
    tinted.copy_to(&mut mat_area)?;
    let to_px = |v: f64| (v * MAT_PX_PER_M).round() as i32;
    let felt = layout.felt;
    let felt_rect = Rect::new(
        border_px + to_px(felt.min[0]),
        border_px + to_px(felt.min[1]),
        to_px(felt.size()[0]),
        to_px(felt.size()[1]),
    );
    let felt_image = textured(
        felt_rect.width,
        felt_rect.height,
        FELT_BGR,
        FELT_SPREAD,
        (60.0, 60.0),
        &mut rng,
    )?;
    let mut felt_area = Mat::roi_mut(&mut image, felt_rect)?;
    felt_image.copy_to(&mut felt_area)?;
    let offset = f64::from(border_px);
    let shift = Matrix3::new(1.0, 0.0, offset, 0.0, 1.0, offset, 0.0, 0.0, 1.0);
    let image_h_table = shift * spec.render_from_board(square_px, 0);
    Ok(TableMat { image, image_h_table })
}

/// A BGR image of `colour` with fractal texture of `spread` gray levels, its cells
/// `cells_px` (x, y) apart: long in x for wood grain, square for felt.
fn textured(
    width: i32,
    height: i32,
    colour: [f64; 3],
    spread: f64,
    cells_px: (f64, f64),
    rng: &mut ChaCha8Rng,
) -> Result<Mat, CalibError> {
    // The field is made square-celled and stretched, so the grain runs along x.
    let stretch = (cells_px.0 / cells_px.1).max(1.0);
    let small_width = ((f64::from(width) / stretch).ceil() as i32).max(1);
    let field = fractal_noise(small_width, height, cells_px.1, 5, rng)?;
    let mut stretched = Mat::default();
    imgproc::resize(
        &field,
        &mut stretched,
        core::Size::new(width, height),
        0.0,
        0.0,
        imgproc::INTER_LINEAR,
    )?;
    let mut image = Mat::new_rows_cols_with_default(height, width, CV_8UC3, Scalar::all(0.0))?;
    let values = stretched.data_typed::<f32>()?;
    for (pixel, &v) in image.data_bytes_mut()?.chunks_exact_mut(3).zip(values) {
        for (channel, base) in pixel.iter_mut().zip(colour) {
            *channel = (base + spread * f64::from(v)).clamp(0.0, 255.0) as u8;
        }
    }
    Ok(image)
}

/// The calibration target as the robot carries it: the board printed on a white plate, BGRA,
/// and the plate's pixels from board metres.
pub fn draw_target(spec: &BoardSpec) -> Result<(Mat, Matrix3<f64>), CalibError> {
    let square_px = 80;
    let margin_px = 40;
    let board = spec.render(square_px, margin_px)?;
    let mut bgra = Mat::default();
    imgproc::cvt_color(&board, &mut bgra, imgproc::COLOR_GRAY2BGRA, 0)?;
    Ok((bgra, spec.render_from_board(square_px, margin_px)))
}
