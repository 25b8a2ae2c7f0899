//! Binary-mask morphology with the footprints Folio uses: a disc for shaping masks (erosion
//! away from a torn edge, opening, bands along an edge), a square where only reach matters and
//! speed does (a wide margin; OpenCV separates a rectangle into two passes).

use crate::VisionError;
use opencv::core::{self, Mat, Point, Scalar, Size};
use opencv::imgproc;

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
