//! Binary-mask morphology with the footprints Folio uses: a disc for shaping masks (erosion
//! away from a torn edge, opening, bands along an edge), a square where only reach matters and
//! speed does (a wide margin; OpenCV separates a rectangle into two passes); and the parts of a
//! mask that seed pixels reach.

use crate::VisionError;
use opencv::core::{self, Mat, Point, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// An elliptic structuring element of radius `radius_px`.
pub fn disc(radius_px: i32) -> Result<Mat, VisionError> {
    let side = 2 * radius_px.max(0) + 1;
    Ok(imgproc::get_structuring_element(
        imgproc::MORPH_ELLIPSE,
        Size::new(side, side),
        Point::new(-1, -1),
    )?)
}

/// `mask` eroded (`MORPH_ERODE`), dilated (`MORPH_DILATE`) or opened (`MORPH_OPEN`) by a disc
/// of radius `radius_px`.
pub fn morph(mask: &Mat, operation: i32, radius_px: i32) -> Result<Mat, VisionError> {
    let mut out = Mat::default();
    imgproc::morphology_ex(
        mask,
        &mut out,
        operation,
        &disc(radius_px)?,
        Point::new(-1, -1),
        1,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    Ok(out)
}

/// `mask` dilated by a square of half-side `radius_px` (separable, so cheap for the wide
/// shadow margin).
pub fn grow_square(mask: &Mat, radius_px: i32) -> Result<Mat, VisionError> {
    let side = 2 * radius_px.max(0) + 1;
    let kernel = imgproc::get_structuring_element(imgproc::MORPH_RECT, Size::new(side, side), Point::new(-1, -1))?;
    let mut grown = Mat::default();
    imgproc::dilate(
        mask,
        &mut grown,
        &kernel,
        Point::new(-1, -1),
        1,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    Ok(grown)
}

/// The connected parts of `mask` (`CV_8UC1`, nonzero inside; `connectivity` 4 or 8) that hold
/// a pixel of `seeds` (`CV_8UC1` of the same size), as 0/255: a reconstruction of the mask from
/// the seeds.
pub fn parts_touching(mask: &Mat, seeds: &Mat, connectivity: i32) -> Result<Mat, VisionError> {
    let mut labels = Mat::default();
    let count = imgproc::connected_components(mask, &mut labels, connectivity, core::CV_32S)?;
    let label_px = labels.data_typed::<i32>()?;
    let mut seeded = vec![false; count.max(1) as usize];
    for (&label, &seed) in label_px.iter().zip(seeds.data_bytes()?) {
        if seed != 0 && label > 0 {
            seeded[label as usize] = true;
        }
    }
    let mut parts = Mat::new_rows_cols_with_default(mask.rows(), mask.cols(), core::CV_8UC1, Scalar::all(0.0))?;
    for (pixel, &label) in parts.data_bytes_mut()?.iter_mut().zip(label_px) {
        if seeded[label as usize] {
            *pixel = 255;
        }
    }
    Ok(parts)
}
