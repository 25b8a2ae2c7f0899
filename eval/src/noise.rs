//! Smooth random fields (fractal value noise) for the tear and damage generators.
//!
//! Each octave is a small grid of uniform random values blown up to the output size with
//! OpenCV's cubic interpolation (one `resize` per octave); octaves halve in cell size and in amplitude and are summed.

use opencv::core::{self, Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;
use rand::Rng;

/// A smooth random field of `width`×`height` pixels, `CV_32FC1`, with values in [-1, 1].
///
/// The first octave has random values every `base_cell_px` pixels, interpolated cubically;
/// each further octave halves the cell size (down to 1 px) and the amplitude. The sum is
/// divided by the total amplitude and clamped to [-1, 1], so the result keeps the range
/// whatever the number of octaves (its spread shrinks a little as octaves are added).
/// `octaves == 0` is treated as 1. Errors when a size is not positive or `base_cell_px`
/// is not a positive finite number.
pub fn fractal_noise(
    width: i32,
    height: i32,
    base_cell_px: f64,
    octaves: u32,
    rng: &mut impl Rng,
) -> opencv::Result<Mat> {
    if width <= 0 || height <= 0 {
        return Err(opencv::Error::new(
            core::StsBadArg,
            format!("fractal_noise: size {width}x{height} is not positive"),
        ));
    }
    if !(base_cell_px.is_finite() && base_cell_px > 0.0) {
        return Err(opencv::Error::new(
            core::StsBadArg,
            format!("fractal_noise: base cell {base_cell_px} px is not a positive number"),
        ));
    }
    let n = (width as usize) * (height as usize);
    let mut acc = vec![0.0f32; n];
    let mut amplitude = 1.0f32;
    let mut total = 0.0f32;
    for octave in 0..octaves.max(1) {
        let cell = (base_cell_px / f64::from(1u32 << octave.min(30))).max(1.0);
        let layer = value_noise(width, height, cell, rng)?;
        for (a, v) in acc.iter_mut().zip(layer.data_typed::<f32>()?) {
            *a += amplitude * v;
        }
        total += amplitude;
        amplitude *= 0.5;
        if cell <= 1.0 {
            break;
        }
    }
    for a in &mut acc {
        *a = (*a / total).clamp(-1.0, 1.0);
    }
    Mat::new_rows_cols_with_data(height, width, &acc)?.try_clone()
}

/// One octave: uniform values in [-1, 1] about every `cell` pixels, cubically interpolated.
///
/// The grid is resized straight to the output size, so the cells are a little smaller than
/// `cell` (the grid has one spare cell each way) and may differ by a few per cent between x
/// and y; this keeps the octave at one pass over the output.
fn value_noise(width: i32, height: i32, cell: f64, rng: &mut impl Rng) -> opencv::Result<Mat> {
    let grid_w = (f64::from(width) / cell).ceil() as i32 + 1;
    let grid_h = (f64::from(height) / cell).ceil() as i32 + 1;
    let values: Vec<f32> = (0..grid_w * grid_h).map(|_| rng.gen_range(-1.0f32..=1.0)).collect();
    let grid = Mat::new_rows_cols_with_data(grid_h, grid_w, &values)?;
    let mut out = Mat::default();
    imgproc::resize(
        &grid,
        &mut out,
        Size::new(width, height),
        0.0,
        0.0,
        imgproc::INTER_CUBIC,
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::CV_32FC1;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn values(m: &Mat) -> Vec<f32> {
        m.data_typed::<f32>().unwrap().to_vec()
    }

    #[test]
    fn size_type_and_range() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let m = fractal_noise(37, 23, 8.0, 3, &mut rng).unwrap();
        assert_eq!((m.cols(), m.rows()), (37, 23));
        assert_eq!(m.typ(), CV_32FC1);
        let v = values(&m);
        assert!(v.iter().all(|x| (-1.0..=1.0).contains(x)));
        let max = v.iter().fold(0.0f32, |a, x| a.max(x.abs()));
        assert!(max > 0.2, "field is nearly flat: max |v| = {max}");
        let mean = v.iter().sum::<f32>() / v.len() as f32;
        assert!(mean.abs() < 0.3, "mean {mean}");
    }

    #[test]
    fn smooth_at_the_cell_scale() {
        // Neighbouring pixels of one octave with 16 px cells differ much less than the
        // field's spread; white noise would differ as much as its spread.
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let m = fractal_noise(128, 128, 16.0, 1, &mut rng).unwrap();
        let v = values(&m);
        let mean = v.iter().sum::<f32>() / v.len() as f32;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / v.len() as f32;
        let mut diff = 0.0f32;
        let mut count = 0.0f32;
        for y in 0..128 {
            for x in 0..127 {
                diff += (v[y * 128 + x + 1] - v[y * 128 + x]).powi(2);
                count += 1.0;
            }
        }
        assert!(diff / count < 0.1 * var, "neighbour variance {} vs {var}", diff / count);
    }

    #[test]
    fn deterministic_per_seed() {
        let a = fractal_noise(40, 30, 5.0, 4, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        let b = fractal_noise(40, 30, 5.0, 4, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        let c = fractal_noise(40, 30, 5.0, 4, &mut ChaCha8Rng::seed_from_u64(8)).unwrap();
        assert_eq!(values(&a), values(&b));
        assert_ne!(values(&a), values(&c));
    }

    #[test]
    fn tiny_cells_and_bad_arguments() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let m = fractal_noise(5, 4, 0.3, 6, &mut rng).unwrap();
        assert_eq!((m.cols(), m.rows()), (5, 4));
        assert!(fractal_noise(0, 4, 3.0, 1, &mut rng).is_err());
        assert!(fractal_noise(4, -1, 3.0, 1, &mut rng).is_err());
        assert!(fractal_noise(4, 4, f64::NAN, 1, &mut rng).is_err());
        assert!(fractal_noise(4, 4, 0.0, 1, &mut rng).is_err());
        assert_eq!(fractal_noise(4, 4, 2.0, 0, &mut rng).unwrap().cols(), 4);
    }
}
