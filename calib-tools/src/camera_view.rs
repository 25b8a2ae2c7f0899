//! Synthetic camera images of flat things (the ChArUco board, the projector pattern) seen by a
//! known camera: the source warped by a homography, supersampled 2× and area-averaged like a
//! sensor would integrate it, the lens distortion applied by remapping, and a little pixel
//! noise. Tests and the benchmark use these to exercise detection on images with known truth.

use crate::board::BoardSpec;
use crate::error::{CalibError, Result};
use folio_core::{CameraIntrinsics, Rigid3};
use nalgebra::{Matrix3, Point2};
use opencv::core::{self, Mat, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};

/// Gray level of the table around whatever is in view.
pub const TABLE_GRAY: f64 = 150.0;

/// Pixel noise added to every view: uniform within ± this many gray levels.
const NOISE_GRAY_LEVELS: i16 = 3;

/// Makes camera images of one camera.
pub struct CameraView {
    camera: CameraIntrinsics,
    /// For each camera pixel, the undistorted pixel it sees (x and y maps for `remap`).
    map: (Mat, Mat),
}

impl CameraView {
    /// Prepares the distortion maps of `camera`.
    pub fn new(camera: CameraIntrinsics) -> Result<Self> {
        Ok(Self {
            map: distortion_maps(&camera)?,
            camera,
        })
    }

    /// The camera image of `source` (8-bit gray) when `camera_from_source` maps its pixels to
    /// undistorted camera pixels; `seed` drives the noise.
    pub fn view(&self, source: &Mat, camera_from_source: &Matrix3<f64>, seed: u64) -> Result<Mat> {
        let size = Size::new(self.camera.width as i32, self.camera.height as i32);
        // Supersample 2×: pixel x of the fine image has its centre at x/2 - 0.25 of the coarse one.
        let fine_from_coarse = Matrix3::new(2.0, 0.0, 0.5, 0.0, 2.0, 0.5, 0.0, 0.0, 1.0);
        let h = fine_from_coarse * camera_from_source;
        let rows: Vec<[f64; 3]> = (0..3).map(|r| [h[(r, 0)], h[(r, 1)], h[(r, 2)]]).collect();
        let h = Mat::from_slice_2d(&rows)?;
        let mut fine = Mat::default();
        imgproc::warp_perspective(
            source,
            &mut fine,
            &h,
            Size::new(size.width * 2, size.height * 2),
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
            Scalar::all(TABLE_GRAY),
        )?;
        let mut ideal = Mat::default();
        imgproc::resize(&fine, &mut ideal, size, 0.0, 0.0, imgproc::INTER_AREA)?;
        let mut distorted = Mat::default();
        imgproc::remap(
            &ideal,
            &mut distorted,
            &self.map.0,
            &self.map.1,
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
            Scalar::all(TABLE_GRAY),
        )?;
        add_noise(&mut distorted, seed)?;
        Ok(distorted)
    }

    /// The camera image of the board at `cam_t_target`, its image `board_image` rendered with
    /// `px_per_square` and `margin_px`, seen through `lens`'s focal lengths and principal point
    /// (usually this view's own camera; another one makes an image from a different camera)
    /// and this view's distortion.
    pub fn board_view(
        &self,
        spec: &BoardSpec,
        board_image: &Mat,
        (px_per_square, margin_px): (u32, u32),
        lens: &CameraIntrinsics,
        cam_t_target: &Rigid3,
        seed: u64,
    ) -> Result<Mat> {
        let k = Matrix3::new(lens.fx, 0.0, lens.cx, 0.0, lens.fy, lens.cy, 0.0, 0.0, 1.0);
        let r = cam_t_target.rotation();
        let t = cam_t_target.translation();
        let camera_from_board =
            k * Matrix3::from_columns(&[r.matrix().column(0).into(), r.matrix().column(1).into(), t]);
        let board_from_render = spec
            .render_from_board(px_per_square, margin_px)
            .try_inverse()
            .ok_or_else(|| CalibError::Invalid("the board rendering is degenerate".into()))?;
        self.view(board_image, &(camera_from_board * board_from_render), seed)
    }
}

/// For each pixel of `camera`'s image, the undistorted pixel it sees: the x and y maps with
/// which `remap` turns an ideal pinhole image into the image the lens makes.
pub fn distortion_maps(camera: &CameraIntrinsics) -> Result<(Mat, Mat)> {
    camera.validate().map_err(|e| CalibError::Invalid(e.to_string()))?;
    let (w, h) = (camera.width as i32, camera.height as i32);
    let mut map_x = Mat::new_rows_cols_with_default(h, w, core::CV_32FC1, Scalar::all(0.0))?;
    let mut map_y = map_x.try_clone()?;
    for y in 0..h {
        for x in 0..w {
            let ideal = camera
                .undistort_pixel(Point2::new(f64::from(x), f64::from(y)))
                .map_err(|e| CalibError::Invalid(e.to_string()))?;
            *map_x.at_2d_mut::<f32>(y, x)? = (camera.fx * ideal.x + camera.cx) as f32;
            *map_y.at_2d_mut::<f32>(y, x)? = (camera.fy * ideal.y + camera.cy) as f32;
        }
    }
    Ok((map_x, map_y))
}

/// Uniform noise of ±[`NOISE_GRAY_LEVELS`] gray levels.
fn add_noise(image: &mut Mat, seed: u64) -> Result<()> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for value in image.data_bytes_mut()? {
        let noisy = i16::from(*value) + rng.gen_range(-NOISE_GRAY_LEVELS..=NOISE_GRAY_LEVELS);
        *value = noisy.clamp(0, 255) as u8;
    }
    Ok(())
}
