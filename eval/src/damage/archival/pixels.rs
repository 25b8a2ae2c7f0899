//! Pixel helpers of the archival filters: the working colour as an OpenCV image and back, a
//! blur that does not pull in the transparent surround, and blending towards a tint.

use super::super::work::Work;
use opencv::core::{self, Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// The fragment's colour as a `CV_32FC3` image.
pub(super) fn colour_mat(frag: &Work) -> opencv::Result<Mat> {
    Mat::new_rows_cols_with_data(frag.height, frag.width * 3, &frag.colour)?
        .reshape(3, frag.height)?
        .try_clone()
}

/// Copies a `CV_32FC3` image of the fragment's size back into its colour, paper pixels only.
pub(super) fn store_colour(frag: &mut Work, image: &Mat) -> opencv::Result<()> {
    let values = image.data_typed::<core::Vec3f>()?;
    for (i, v) in values.iter().enumerate() {
        if frag.alpha[i] != 0 {
            frag.colour[i * 3..i * 3 + 3].copy_from_slice(&v.0);
        }
    }
    Ok(())
}

/// The paper's coverage (alpha / 255) as a `CV_32FC1` image.
pub(super) fn coverage_mat(frag: &Work) -> opencv::Result<Mat> {
    let coverage: Vec<f32> = frag.alpha.iter().map(|&a| f32::from(a) / 255.0).collect();
    Mat::new_rows_cols_with_data(frag.height, frag.width, &coverage)?.try_clone()
}

/// `image` (`CV_32FC3`) filtered by `filter` as if the transparent surround were not there:
/// the colour weighted by coverage is filtered, then divided by the filtered coverage.
pub(super) fn filter_on_paper(
    frag: &Work,
    image: &Mat,
    filter: impl Fn(&Mat, &mut Mat) -> opencv::Result<()>,
) -> opencv::Result<Mat> {
    let coverage = coverage_mat(frag)?;
    let mut coverage3 = Mat::default();
    core::merge(
        &core::Vector::<Mat>::from_iter([coverage.try_clone()?, coverage.try_clone()?, coverage.try_clone()?]),
        &mut coverage3,
    )?;
    let mut weighted = Mat::default();
    core::multiply(image, &coverage3, &mut weighted, 1.0, -1)?;
    let (mut spread, mut spread_coverage) = (Mat::default(), Mat::default());
    filter(&weighted, &mut spread)?;
    filter(&coverage3, &mut spread_coverage)?;
    let mut floor = Mat::default();
    core::max(&spread_coverage, &core::Scalar::all(1e-3), &mut floor)?;
    let mut out = Mat::default();
    core::divide2(&spread, &floor, &mut out, 1.0, -1)?;
    Ok(out)
}

/// A Gaussian blur of `sigma` px on the paper only (see [`filter_on_paper`]).
pub(super) fn blur_on_paper(frag: &Work, image: &Mat, sigma: f64) -> opencv::Result<Mat> {
    filter_on_paper(frag, image, |src, dst| {
        imgproc::gaussian_blur(src, dst, Size::new(0, 0), sigma, sigma, core::BORDER_REPLICATE)
    })
}

/// Moves pixel `i` towards `colour * tint` (per channel) by `amount` in [0, 1].
pub(super) fn tint(colour: &mut [f32], i: usize, tint: [f32; 3], amount: f32) {
    let a = amount.clamp(0.0, 1.0);
    for c in 0..3 {
        colour[i * 3 + c] *= 1.0 - a + a * tint[c];
    }
}
