//! The simulated camera: what a pinhole camera with lens distortion sees of the table, the
//! fragments on it (each with a soft shadow), the target the robot holds, and the projector's
//! light, under lighting that falls off towards the edges, with sensor noise.
//!
//! Everything in view is flat, so each layer reaches the undistorted ("ideal") image through a
//! homography. A layer is warped into a 2× supersampled patch and area-averaged, as a sensor
//! integrates light; the colours are reflectances, and the image is reflectance × light
//! (ambient fall-off plus the projector frame warped through the true camera–projector
//! mapping). The lens's distortion is applied last, by remapping, then the noise.

use crate::layout::{plane_homography, CellLayout};
use crate::table_mat::draw_table;
use folio_calib::camera_view::distortion_maps;
use folio_calib::homography::transfer;
use folio_calib::CalibError;
use nalgebra::{Matrix3, Point2};
use opencv::core::{self, Mat, Rect, Scalar, Size, CV_32FC1, CV_32FC3, CV_32FC4, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Darkest share of the light at the image's corners (vignetting and the lamp's fall-off).
const CORNER_FALL_OFF: f64 = 0.22;

/// How much darker the table is in a fragment's shadow, at its deepest.
const SHADOW_DEPTH: f64 = 0.35;

/// The shadow's offset (away from the lamp) and softness, ideal pixels.
const SHADOW_OFFSET_PX: f64 = 1.5;
const SHADOW_BLUR_PX: f64 = 1.8;

/// Sensor noise: a floor and a share of the signal (shot noise), gray levels.
const NOISE_FLOOR: f64 = 1.2;
const NOISE_SHARE: f64 = 0.008;

/// Something flat in view: a BGRA picture (alpha its coverage; colour premultiplied, i.e. 0
/// where alpha is 0) and its homography to ideal camera pixels.
pub struct Layer<'a> {
    /// BGRA `CV_8UC4`.
    pub bgra: &'a Mat,
    /// Picture pixels to undistorted camera pixels.
    pub ideal_h_layer: Matrix3<f64>,
    /// Whether it lies on the table and casts a shadow there.
    pub casts_shadow: bool,
}

/// The light in the room when a frame is taken.
pub struct Lighting<'a> {
    /// The lamps, as a share of full light (1: the working light).
    pub ambient: f64,
    /// The projector's frame (BGRA as OpenCV reads it, the projector's resolution), or
    /// `None` when it is off.
    pub projector_bgra: Option<&'a Mat>,
    /// The projector's full white, as a share of the working light.
    pub projector_gain: f64,
}

/// A camera fixed over the table.
pub struct SimCamera {
    size: Size,
    /// The bare table's reflectance, ideal pixels, `CV_32FC3` in 0..255.
    table: Mat,
    /// Ambient light at each ideal pixel, 0..1.
    fall_off: Mat,
    distortion: (Mat, Mat),
    ideal_h_projector: Matrix3<f64>,
}

/// Ideal pixels to the 2× supersampled grid (pixel centres at `2x + 0.5`).
fn fine_from_ideal() -> Matrix3<f64> {
    Matrix3::new(2.0, 0.0, 0.5, 0.0, 2.0, 0.5, 0.0, 0.0, 1.0)
}

fn to_mat(h: &Matrix3<f64>) -> Result<Mat, CalibError> {
    let rows: Vec<[f64; 3]> = (0..3).map(|r| [h[(r, 0)], h[(r, 1)], h[(r, 2)]]).collect();
    Ok(Mat::from_slice_2d(&rows)?)
}

impl SimCamera {
    /// The camera of `layout` looking at its table; `seed` drives the textures.
    pub fn new(layout: &CellLayout, seed: u64) -> Result<Self, CalibError> {
        let camera = &layout.camera;
        let size = Size::new(camera.width as i32, camera.height as i32);
        let mat = draw_table(layout, seed)?;
        let ideal_h_table = layout.ideal_h_table();
        let table_h_image = mat
            .image_h_table
            .try_inverse()
            .ok_or_else(|| CalibError::Degenerate("the table picture's scale is zero".into()))?;
        let fine_h_image = fine_from_ideal() * ideal_h_table * table_h_image;
        let mut fine = Mat::default();
        imgproc::warp_perspective(
            &mat.image,
            &mut fine,
            &to_mat(&fine_h_image)?,
            Size::new(size.width * 2, size.height * 2),
            imgproc::INTER_LINEAR,
            core::BORDER_REPLICATE,
            Scalar::all(0.0),
        )?;
        let mut ideal = Mat::default();
        imgproc::resize(&fine, &mut ideal, size, 0.0, 0.0, imgproc::INTER_AREA)?;
        let mut table = Mat::default();
        ideal.convert_to(&mut table, CV_32FC3, 1.0, 0.0)?;
        Ok(Self {
            size,
            table,
            fall_off: fall_off(size)?,
            distortion: distortion_maps(camera)?,
            ideal_h_projector: layout.ideal_h_projector(),
        })
    }

    /// A frame: `layers` drawn in order over the table, under `lighting`; `seed` drives the
    /// noise. BGR `CV_8UC3`, the camera's size.
    pub fn capture(&self, layers: &[Layer], lighting: &Lighting, seed: u64) -> Result<Mat, CalibError> {
        let mut reflectance = self.table.try_clone()?;
        for layer in layers {
            self.draw_layer(&mut reflectance, layer)?;
        }
        let light = self.light(lighting)?;
        let mut lit = Mat::default();
        core::multiply(&reflectance, &light, &mut lit, 1.0, -1)?;
        let mut distorted = Mat::default();
        imgproc::remap(
            &lit,
            &mut distorted,
            &self.distortion.0,
            &self.distortion.1,
            imgproc::INTER_LINEAR,
            core::BORDER_REPLICATE,
            Scalar::all(0.0),
        )?;
        add_noise(&distorted, seed)
    }

    /// The light at each ideal pixel, three channels, in shares of the working light.
    fn light(&self, lighting: &Lighting) -> Result<Mat, CalibError> {
        let mut ambient = Mat::default();
        self.fall_off
            .convert_to(&mut ambient, CV_32FC1, lighting.ambient, 0.0)?;
        let mut light = Mat::default();
        core::merge(
            &core::Vector::<Mat>::from_iter([ambient.clone(), ambient.clone(), ambient]),
            &mut light,
        )?;
        let Some(frame) = lighting.projector_bgra else {
            return Ok(light);
        };
        let mut bgr = Mat::default();
        imgproc::cvt_color(frame, &mut bgr, imgproc::COLOR_BGRA2BGR, 0)?;
        // Supersampled like the layers: a sharp pattern edge sampled once per pixel would
        // alias, and the corners found in it would move.
        let mut fine = Mat::default();
        imgproc::warp_perspective(
            &bgr,
            &mut fine,
            &to_mat(&(fine_from_ideal() * self.ideal_h_projector))?,
            Size::new(self.size.width * 2, self.size.height * 2),
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )?;
        let mut cast = Mat::default();
        imgproc::resize(&fine, &mut cast, self.size, 0.0, 0.0, imgproc::INTER_AREA)?;
        let mut cast_light = Mat::default();
        cast.convert_to(&mut cast_light, CV_32FC3, lighting.projector_gain / 255.0, 0.0)?;
        let mut total = Mat::default();
        core::add(&light, &cast_light, &mut total, &core::no_array(), -1)?;
        Ok(total)
    }

    /// Draws one layer (and its shadow) into `reflectance`.
    fn draw_layer(&self, reflectance: &mut Mat, layer: &Layer) -> Result<(), CalibError> {
        let (w, h) = (layer.bgra.cols(), layer.bgra.rows());
        let corners = [
            (0.0, 0.0),
            (f64::from(w), 0.0),
            (f64::from(w), f64::from(h)),
            (0.0, f64::from(h)),
        ]
        .map(|(x, y)| transfer(&layer.ideal_h_layer, &Point2::new(x - 0.5, y - 0.5)));
        let margin = (SHADOW_OFFSET_PX + 4.0 * SHADOW_BLUR_PX).ceil();
        let (min_x, max_x) = corners.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.x), hi.max(p.x))
        });
        let (min_y, max_y) = corners.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.y), hi.max(p.y))
        });
        if !(min_x.is_finite() && max_x.is_finite() && min_y.is_finite() && max_y.is_finite()) {
            return Ok(());
        }
        let clip = |v: f64, limit: i32| (v.clamp(0.0, f64::from(limit))) as i32;
        let x0 = clip((min_x - margin).floor(), self.size.width);
        let y0 = clip((min_y - margin).floor(), self.size.height);
        let x1 = clip((max_x + margin).ceil(), self.size.width);
        let y1 = clip((max_y + margin).ceil(), self.size.height);
        if x1 <= x0 || y1 <= y0 {
            return Ok(());
        }
        let patch = Rect::new(x0, y0, x1 - x0, y1 - y0);
        let shift = Matrix3::new(
            1.0,
            0.0,
            -2.0 * f64::from(x0),
            0.0,
            1.0,
            -2.0 * f64::from(y0),
            0.0,
            0.0,
            1.0,
        );
        let mut fine = Mat::default();
        imgproc::warp_perspective(
            layer.bgra,
            &mut fine,
            &to_mat(&(shift * fine_from_ideal() * layer.ideal_h_layer))?,
            Size::new(patch.width * 2, patch.height * 2),
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )?;
        let mut fine_float = Mat::default();
        fine.convert_to(&mut fine_float, CV_32FC4, 1.0, 0.0)?;
        let mut coverage = Mat::default();
        imgproc::resize(&fine_float, &mut coverage, patch.size(), 0.0, 0.0, imgproc::INTER_AREA)?;
        let mut target = Mat::roi_mut(reflectance, patch)?;
        if layer.casts_shadow {
            darken_under_shadow(&mut target, &coverage)?;
        }
        composite(&mut target, &coverage)
    }
}

/// Ambient light: 1 at the centre, `1 - CORNER_FALL_OFF` at the corners, quadratic in the
/// distance from the centre, with a slight slope from the lamp's side.
fn fall_off(size: Size) -> Result<Mat, CalibError> {
    let mut light = Mat::new_rows_cols_with_default(size.height, size.width, CV_32FC1, Scalar::all(0.0))?;
    let (cx, cy) = (f64::from(size.width) / 2.0, f64::from(size.height) / 2.0);
    let corner = cx.hypot(cy);
    let width = size.width as usize;
    for (i, value) in light.data_typed_mut::<f32>()?.iter_mut().enumerate() {
        let (x, y) = ((i % width) as f64, (i / width) as f64);
        let r = (x - cx).hypot(y - cy) / corner;
        let slope = 1.0 + 0.05 * (0.5 - x / f64::from(size.width));
        *value = ((1.0 - CORNER_FALL_OFF * r * r) * slope) as f32;
    }
    Ok(light)
}

/// Darkens `target` (BGR float) under the blurred, offset coverage of `coverage` (BGRA float).
fn darken_under_shadow(target: &mut impl MatTrait, coverage: &Mat) -> Result<(), CalibError> {
    let mut alpha = Mat::default();
    core::extract_channel(coverage, &mut alpha, 3)?;
    let offset = Mat::from_slice_2d(&[[1.0, 0.0, SHADOW_OFFSET_PX], [0.0, 1.0, SHADOW_OFFSET_PX]])?;
    let mut moved = Mat::default();
    imgproc::warp_affine(
        &alpha,
        &mut moved,
        &offset,
        alpha.size()?,
        imgproc::INTER_LINEAR,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let mut soft = Mat::default();
    imgproc::gaussian_blur_def(&moved, &mut soft, Size::new(0, 0), SHADOW_BLUR_PX)?;
    let shade = soft.data_typed::<f32>()?;
    let cols = alpha.cols() as usize;
    for (row_index, row) in (0..target.rows()).zip(shade.chunks_exact(cols)) {
        let pixels = target.at_row_mut::<core::Vec3f>(row_index)?;
        for (pixel, &s) in pixels.iter_mut().zip(row) {
            let keep = 1.0 - SHADOW_DEPTH as f32 * (s / 255.0);
            for channel in pixel.iter_mut() {
                *channel *= keep;
            }
        }
    }
    Ok(())
}

/// `target = coverage.bgr + target · (1 - coverage.alpha)` (premultiplied "over").
fn composite(target: &mut impl MatTrait, coverage: &Mat) -> Result<(), CalibError> {
    for row_index in 0..target.rows() {
        let source = coverage.at_row::<core::Vec4f>(row_index)?;
        let pixels = target.at_row_mut::<core::Vec3f>(row_index)?;
        for (pixel, over) in pixels.iter_mut().zip(source) {
            let keep = 1.0 - over[3] / 255.0;
            for c in 0..3 {
                pixel[c] = over[c] + pixel[c] * keep;
            }
        }
    }
    Ok(())
}

/// Quantises to 8 bits with sensor noise.
fn add_noise(image: &Mat, seed: u64) -> Result<Mat, CalibError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let unit = Normal::new(0.0, 1.0).map_err(|e| CalibError::Invalid(e.to_string()))?;
    let mut out = Mat::new_rows_cols_with_default(image.rows(), image.cols(), CV_8UC3, Scalar::all(0.0))?;
    let values = image.data_typed::<core::Vec3f>()?;
    for (pixel, value) in out.data_bytes_mut()?.chunks_exact_mut(3).zip(values) {
        for (channel, &v) in pixel.iter_mut().zip(value.iter()) {
            let v = f64::from(v);
            let noisy = v + (NOISE_FLOOR + NOISE_SHARE * v) * unit.sample(&mut rng);
            *channel = noisy.round().clamp(0.0, 255.0) as u8;
        }
    }
    Ok(out)
}

/// A layer's homography when it lies flat at `height_m` above the table (0: on it), its
/// pixels mapped to table metres by `table_h_layer`.
pub fn on_table(layout: &CellLayout, table_h_layer: &Matrix3<f64>, height_m: f64) -> Matrix3<f64> {
    let lifted = layout.cam_t_table.then_after(&folio_core::Rigid3::from_parts(
        nalgebra::Rotation3::identity(),
        nalgebra::Vector3::new(0.0, 0.0, -height_m),
    ));
    plane_homography(&layout.camera, &lifted) * table_h_layer
}
