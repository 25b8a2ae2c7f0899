//! A model of the bare table's appearance, and how far each pixel is from it.
//!
//! Lightness varies smoothly over the table (lamps, vignetting), so it is fitted as a quadratic
//! surface in x and y; the colour (CIELAB a, b) is taken as constant. The spread of each channel
//! (a robust standard deviation: 1.4826 × median absolute deviation) measures the table's
//! texture. A pixel's *paper score* is its distance from the table in units of that spread,
//! with darkening counted only a quarter as much as brightening: a shadow is darker table of the
//! same colour, while paper is lighter than the table or of another colour.

use crate::VisionError;
use nalgebra::{SMatrix, SVector};
use opencv::core::{Mat, CV_32FC1, CV_8UC1, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;

/// Smallest spread allowed per channel, in 8-bit Lab units, so that a perfectly flat table
/// does not make every speck of noise look like paper.
const MIN_SPREAD: f32 = 1.5;
/// How much less a darkening counts than a brightening of the same size.
const SHADOW_DISCOUNT: f32 = 4.0;
/// Table pixels are sampled on a grid with this step when fitting.
const SAMPLE_STEP: usize = 3;
/// Fewest table samples needed for a fit.
const MIN_SAMPLES: usize = 200;

/// The fitted table appearance.
#[derive(Debug, Clone, PartialEq)]
pub struct TableModel {
    /// Lightness surface coefficients of 1, u, v, u², uv, v², with u = x / width and
    /// v = y / height.
    lightness: [f64; 6],
    a: f32,
    b: f32,
    spread: [f32; 3],
}

/// An image converted to CIELAB, 8-bit channels, kept as one interleaved buffer.
pub struct LabImage {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
}

impl LabImage {
    /// Converts a BGR `CV_8UC3` image.
    pub fn from_bgr(image: &Mat) -> Result<Self, VisionError> {
        if image.typ() != CV_8UC3 {
            return Err(VisionError::Segment {
                problem: format!("segmentation needs an 8-bit BGR image, got OpenCV type {}", image.typ()),
            });
        }
        let mut lab = Mat::default();
        imgproc::cvt_color_def(image, &mut lab, imgproc::COLOR_BGR2Lab)?;
        let lab = if lab.is_continuous() { lab } else { lab.try_clone()? };
        Ok(Self {
            width: image.cols() as usize,
            height: image.rows() as usize,
            pixels: lab.data_bytes()?.to_vec(),
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }
}

fn monomials(x: usize, y: usize, width: usize, height: usize) -> SVector<f64, 6> {
    let u = x as f64 / width as f64;
    let v = y as f64 / height as f64;
    SVector::<f64, 6>::from([1.0, u, v, u * u, u * v, v * v])
}

fn robust_spread(values: &mut [f32], centre: f32) -> f32 {
    for value in values.iter_mut() {
        *value = (*value - centre).abs();
    }
    (1.4826 * median(values)).max(MIN_SPREAD)
}

fn median(values: &mut [f32]) -> f32 {
    let mid = values.len() / 2;
    let (_, value, _) = values.select_nth_unstable_by(mid, f32::total_cmp);
    *value
}

impl TableModel {
    /// Fits the model to the pixels where `is_table(x, y)` holds (sampled on a grid).
    /// Errors when too few table pixels are left to fit it.
    pub fn fit(lab: &LabImage, is_table: impl Fn(usize, usize) -> bool) -> Result<Self, VisionError> {
        let mut normal = SMatrix::<f64, 6, 6>::zeros();
        let mut rhs = SVector::<f64, 6>::zeros();
        let (mut lightness, mut a, mut b) = (Vec::new(), Vec::new(), Vec::new());
        for y in (0..lab.height).step_by(SAMPLE_STEP) {
            for x in (0..lab.width).step_by(SAMPLE_STEP) {
                if !is_table(x, y) {
                    continue;
                }
                let [l, pa, pb] = lab.pixel(x, y);
                let m = monomials(x, y, lab.width, lab.height);
                normal += m * m.transpose();
                rhs += m * f64::from(l);
                lightness.push((x, y, f32::from(l)));
                a.push(f32::from(pa));
                b.push(f32::from(pb));
            }
        }
        if lightness.len() < MIN_SAMPLES {
            return Err(VisionError::Segment {
                problem: format!(
                    "too little bare table is visible to model it ({} sampled pixels, at least {MIN_SAMPLES} needed)",
                    lightness.len()
                ),
            });
        }
        let coefficients = normal
            .cholesky()
            .map(|c| c.solve(&rhs))
            .ok_or_else(|| VisionError::Segment {
                problem: "the bare table pixels do not determine a lightness surface".into(),
            })?;
        let surface = |x: usize, y: usize| coefficients.dot(&monomials(x, y, lab.width, lab.height)) as f32;
        let mut residuals: Vec<f32> = lightness.iter().map(|&(x, y, l)| l - surface(x, y)).collect();
        let a_centre = median(&mut a);
        let b_centre = median(&mut b);
        let spread = [
            robust_spread(&mut residuals, 0.0),
            robust_spread(&mut a, a_centre),
            robust_spread(&mut b, b_centre),
        ];
        Ok(Self {
            lightness: coefficients.into(),
            a: a_centre,
            b: b_centre,
            spread,
        })
    }

    /// The paper score of every pixel, `CV_32FC1`: 0 on typical table, growing with the
    /// distance from the table's appearance in units of its spread.
    pub fn paper_score(&self, lab: &LabImage) -> Result<Mat, VisionError> {
        let mut score = Mat::new_rows_cols_with_default(
            lab.height as i32,
            lab.width as i32,
            CV_32FC1,
            opencv::core::Scalar::all(0.0),
        )?;
        let values = score.data_typed_mut::<f32>()?;
        let [c0, c1, c2, c3, c4, c5] = self.lightness;
        let inverse_spread = self.spread.map(|s| 1.0 / s);
        for y in 0..lab.height {
            // Along a row the surface is a quadratic in u with these coefficients.
            let v = y as f64 / lab.height as f64;
            let (k0, k1, k2) = (c0 + c2 * v + c5 * v * v, c1 + c4 * v, c3);
            let row = &lab.pixels[3 * y * lab.width..3 * (y + 1) * lab.width];
            let out = &mut values[y * lab.width..(y + 1) * lab.width];
            for (x, (pixel, value)) in row.chunks_exact(3).zip(out.iter_mut()).enumerate() {
                let u = x as f64 / lab.width as f64;
                let expected = (k0 + u * (k1 + u * k2)) as f32;
                let dl = (f32::from(pixel[0]) - expected) * inverse_spread[0];
                let dl = if dl < 0.0 { dl / SHADOW_DISCOUNT } else { dl };
                let da = (f32::from(pixel[1]) - self.a) * inverse_spread[1];
                let db = (f32::from(pixel[2]) - self.b) * inverse_spread[2];
                *value = (dl * dl + da * da + db * db).sqrt();
            }
        }
        Ok(score)
    }
}

/// `score` (`CV_32FC1`) as 8 bits, `value × gain` clamped to 255, for thresholding.
pub fn score_to_u8(score: &Mat, gain: f64) -> Result<Mat, VisionError> {
    let mut bytes = Mat::default();
    score.convert_to(&mut bytes, CV_8UC1, gain, 0.0)?;
    Ok(bytes)
}
