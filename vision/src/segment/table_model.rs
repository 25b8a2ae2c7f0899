//! A model of the bare table's appearance, and how far each pixel is from it.
//!
//! Light varies smoothly over the table (lamps, vignetting), and with it the lightness and the
//! colour (a dimmer brown table is a less saturated one in CIELAB), so each channel (L, a, b)
//! is fitted as a quadratic surface in x and y. The fit is repeated without the samples that
//! lie more than three spreads from it, so that paper or a stain among the samples (fragments
//! across the classical method's border ring) does not bend it. The spread of each channel (a
//! robust standard deviation: 1.4826 × median absolute deviation) measures the table's
//! texture. A pixel's *paper score* is its distance from the table in units of that spread,
//! with darkening counted only a quarter as much as brightening: a shadow is darker table of
//! the same colour, while paper is lighter than the table or of another colour.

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
/// Table pixels are sampled on a grid of about this many points when fitting (every 4th pixel
/// of a 1080p frame, every pixel of a small image).
const SAMPLE_GRID_POINTS: usize = 120_000;
/// How often the surfaces are fitted again without the samples that the last fit calls unlike
/// the table.
const REFITS: usize = 2;
/// A sample further than this many spreads from a surface is left out of the next fit.
const TYPICAL_SPREADS: f64 = 3.0;
/// The spread is measured on every this many fitted samples (a median needs fewer samples than
/// a surface fit to settle, and sorting them all is most of a fit's time).
const SPREAD_STRIDE: usize = 4;
/// Fewest table samples needed for a fit.
const MIN_SAMPLES: usize = 200;

/// The fitted table appearance.
#[derive(Debug, Clone, PartialEq)]
pub struct TableModel {
    /// Per channel (L, a, b), the coefficients of the surface over 1, u, v, u², uv, v², with
    /// u = x / width and v = y / height.
    surfaces: [[f64; 6]; 3],
    /// Per channel, the robust spread of the table around its surface.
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

/// One sampled table pixel: its monomials and its L, a, b.
struct Sample {
    at: SVector<f64, 6>,
    pixel: [f64; 3],
}

/// A surface's value at a point given by its monomials.
fn surface_value(coefficients: &[f64; 6], at: &SVector<f64, 6>) -> f64 {
    coefficients.iter().zip(at.iter()).map(|(c, m)| c * m).sum()
}

fn monomials(x: usize, y: usize, width: usize, height: usize) -> SVector<f64, 6> {
    let u = x as f64 / width as f64;
    let v = y as f64 / height as f64;
    SVector::<f64, 6>::from([1.0, u, v, u * u, u * v, v * v])
}

/// The robust spread of `residuals` around zero (1.4826 × their median absolute value), at
/// least [`MIN_SPREAD`]; reorders and overwrites them.
fn robust_spread(residuals: &mut [f32]) -> f32 {
    for value in residuals.iter_mut() {
        *value = value.abs();
    }
    (1.4826 * median(residuals)).max(MIN_SPREAD)
}

fn median(values: &mut [f32]) -> f32 {
    let mid = values.len() / 2;
    let (_, value, _) = values.select_nth_unstable_by(mid, f32::total_cmp);
    *value
}

impl TableModel {
    /// Fits the model to the pixels where `is_table(x, y)` holds (sampled on a grid), then
    /// again without the samples that the fit calls unlike the table (paper or stains among
    /// them). Errors when too few table pixels are left to fit it.
    pub fn fit(lab: &LabImage, is_table: impl Fn(usize, usize) -> bool) -> Result<Self, VisionError> {
        let step = ((lab.width * lab.height) as f64 / SAMPLE_GRID_POINTS as f64)
            .sqrt()
            .floor()
            .max(1.0) as usize;
        let mut samples = Vec::new();
        for y in (0..lab.height).step_by(step) {
            for x in (0..lab.width).step_by(step) {
                if is_table(x, y) {
                    samples.push(Sample {
                        at: monomials(x, y, lab.width, lab.height),
                        pixel: lab.pixel(x, y).map(f64::from),
                    });
                }
            }
        }
        let mut model = Self::fit_samples(&samples)?;
        for _ in 0..REFITS {
            samples.retain(|sample| model.is_typical(sample));
            model = Self::fit_samples(&samples)?;
        }
        Ok(model)
    }

    /// The least-squares surfaces through `samples` and the robust spread around them.
    fn fit_samples(samples: &[Sample]) -> Result<Self, VisionError> {
        if samples.len() < MIN_SAMPLES {
            return Err(VisionError::Segment {
                problem: format!(
                    "too little bare table is visible to model it ({} sampled pixels, at least {MIN_SAMPLES} needed)",
                    samples.len()
                ),
            });
        }
        let mut normal = SMatrix::<f64, 6, 6>::zeros();
        let mut rhs = SMatrix::<f64, 6, 3>::zeros();
        for sample in samples {
            normal += sample.at * sample.at.transpose();
            for (channel, &value) in sample.pixel.iter().enumerate() {
                rhs.column_mut(channel).axpy(value, &sample.at, 1.0);
            }
        }
        let coefficients = normal
            .cholesky()
            .map(|c| c.solve(&rhs))
            .ok_or_else(|| VisionError::Segment {
                problem: "the bare table pixels do not determine a surface over the table".into(),
            })?;
        let surfaces: [[f64; 6]; 3] = std::array::from_fn(|channel| coefficients.column(channel).into_owned().into());
        let spread = std::array::from_fn(|channel| {
            let mut residuals: Vec<f32> = samples
                .iter()
                .step_by(SPREAD_STRIDE)
                .map(|sample| (sample.pixel[channel] - surface_value(&surfaces[channel], &sample.at)) as f32)
                .collect();
            robust_spread(&mut residuals)
        });
        Ok(Self { surfaces, spread })
    }

    /// Whether `sample` lies within [`TYPICAL_SPREADS`] spreads of the surfaces in every
    /// channel.
    fn is_typical(&self, sample: &Sample) -> bool {
        (0..3).all(|channel| {
            let residual = sample.pixel[channel] - surface_value(&self.surfaces[channel], &sample.at);
            residual.abs() <= TYPICAL_SPREADS * f64::from(self.spread[channel])
        })
    }

    /// The paper score of every pixel, `CV_32FC1`: 0 on typical table, growing with the
    /// distance from the table's appearance in units of its spread, darkening counted a
    /// quarter as much as brightening.
    pub fn paper_score(&self, lab: &LabImage) -> Result<Mat, VisionError> {
        let mut score = blank_score(lab)?;
        let values = score.data_typed_mut::<f32>()?;
        self.for_each_residual(lab, |i, residual| values[i] = distance(residual, SHADOW_DISCOUNT));
        Ok(score)
    }

    /// [`Self::paper_score`], and beside it, from the same pass, the score with darkening
    /// counted in full: how unlike the *lit* table each pixel is (`CV_32FC1`). A shadow scores
    /// as table in the first and as paper in the second.
    pub fn paper_and_lit_scores(&self, lab: &LabImage) -> Result<(Mat, Mat), VisionError> {
        let (mut score, mut lit) = (blank_score(lab)?, blank_score(lab)?);
        let (values, lit_values) = (score.data_typed_mut::<f32>()?, lit.data_typed_mut::<f32>()?);
        self.for_each_residual(lab, |i, residual| {
            values[i] = distance(residual, SHADOW_DISCOUNT);
            lit_values[i] = distance(residual, 1.0);
        });
        Ok((score, lit))
    }

    /// Calls `visit` with each pixel's index and its residual from the surfaces (L, a, b) in
    /// units of the spread.
    fn for_each_residual(&self, lab: &LabImage, mut visit: impl FnMut(usize, [f32; 3])) {
        let inverse_spread = self.spread.map(|s| 1.0 / s);
        for y in 0..lab.height {
            // Along a row each channel's surface is a quadratic in u.
            let v = y as f64 / lab.height as f64;
            let along_row = self
                .surfaces
                .map(|[c0, c1, c2, c3, c4, c5]| (c0 + c2 * v + c5 * v * v, c1 + c4 * v, c3));
            let row = &lab.pixels[3 * y * lab.width..3 * (y + 1) * lab.width];
            for (x, pixel) in row.chunks_exact(3).enumerate() {
                let u = x as f64 / lab.width as f64;
                visit(
                    y * lab.width + x,
                    std::array::from_fn(|channel| {
                        let (k0, k1, k2) = along_row[channel];
                        let expected = (k0 + u * (k1 + u * k2)) as f32;
                        (f32::from(pixel[channel]) - expected) * inverse_spread[channel]
                    }),
                );
            }
        }
    }
}

/// A zero `CV_32FC1` score map of `lab`'s size.
fn blank_score(lab: &LabImage) -> Result<Mat, VisionError> {
    Ok(Mat::new_rows_cols_with_default(
        lab.height as i32,
        lab.width as i32,
        CV_32FC1,
        opencv::core::Scalar::all(0.0),
    )?)
}

/// The length of `residual` (L, a, b in spreads) with darkening divided by `shadow_discount`.
fn distance([dl, da, db]: [f32; 3], shadow_discount: f32) -> f32 {
    let dl = if dl < 0.0 { dl / shadow_discount } else { dl };
    (dl * dl + da * da + db * db).sqrt()
}

/// `score` (`CV_32FC1`) as 8 bits, `value × gain` clamped to 255, for thresholding.
pub fn score_to_u8(score: &Mat, gain: f64) -> Result<Mat, VisionError> {
    let mut bytes = Mat::default();
    score.convert_to(&mut bytes, CV_8UC1, gain, 0.0)?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Scalar, Vec3b};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const WIDTH: i32 = 480;
    const HEIGHT: i32 = 320;
    /// Where the white sheet lies: a corner, inside any border ring.
    const SHEET: (i32, i32) = (90, 70);

    /// A brown table lit from off-centre (gain 1.05 in the middle of the light down to about
    /// 0.65 in the far corner) with sensor noise, and a white sheet in the top-left corner.
    fn lit_table_with_a_sheet() -> Mat {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut image = Mat::new_rows_cols_with_default(HEIGHT, WIDTH, CV_8UC3, Scalar::all(0.0)).expect("image");
        let (cx, cy) = (0.6 * f64::from(WIDTH), 0.55 * f64::from(HEIGHT));
        let reach = f64::from(WIDTH).hypot(f64::from(HEIGHT));
        for y in 0..HEIGHT {
            for x in 0..WIDTH {
                let base = if x < SHEET.0 && y < SHEET.1 {
                    [225.0, 228.0, 230.0]
                } else {
                    [38.0, 62.0, 96.0]
                };
                let r = (f64::from(x) - cx).hypot(f64::from(y) - cy) / reach;
                let gain = 1.05 - 1.2 * r * r;
                let pixel =
                    base.map(|value: f64| (value * gain + rng.gen_range(-3.0..3.0)).round().clamp(0.0, 255.0) as u8);
                *image.at_2d_mut::<Vec3b>(y, x).expect("pixel") = Vec3b::from(pixel);
            }
        }
        image
    }

    /// The score's values on the table and on the sheet.
    fn table_and_sheet_scores(model: &TableModel, lab: &LabImage) -> (Vec<f32>, Vec<f32>) {
        let score = model.paper_score(lab).expect("score");
        let values = score.data_typed::<f32>().expect("f32");
        let (mut table, mut sheet) = (Vec::new(), Vec::new());
        for (i, &value) in values.iter().enumerate() {
            let (x, y) = (i as i32 % WIDTH, i as i32 / WIDTH);
            if x < SHEET.0 && y < SHEET.1 {
                sheet.push(value);
            } else {
                table.push(value);
            }
        }
        (table, sheet)
    }

    fn percentile(values: &mut [f32], fraction: f64) -> f32 {
        let k = ((values.len() - 1) as f64 * fraction).round() as usize;
        *values.select_nth_unstable_by(k, f32::total_cmp).1
    }

    #[test]
    fn the_whole_lit_table_is_table_like_even_with_a_sheet_among_the_samples() {
        let lab = LabImage::from_bgr(&lit_table_with_a_sheet()).expect("lab");
        // Every pixel is offered as table, the sheet too (4 % of the samples), as when
        // fragments lie across the classical method's border ring.
        let model = TableModel::fit(&lab, |_, _| true).expect("fit");
        let (mut table, mut sheet) = table_and_sheet_scores(&model, &lab);
        let table_99 = percentile(&mut table, 0.99);
        let sheet_1 = percentile(&mut sheet, 0.01);
        assert!(table_99 < 3.0, "99 % of the table within {table_99} spreads");
        assert!(sheet_1 > 20.0, "99 % of the sheet beyond {sheet_1} spreads");
    }

    #[test]
    fn too_few_table_pixels_are_refused() {
        let lab = LabImage::from_bgr(&lit_table_with_a_sheet()).expect("lab");
        let message = TableModel::fit(&lab, |x, y| x < 6 && y < 6)
            .expect_err("4 samples")
            .to_string();
        assert!(message.contains("too little bare table"), "{message}");
    }
}
