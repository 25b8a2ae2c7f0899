//! Warping an image by a 2D similarity pose, the one place where a [`Similarity2`] becomes
//! OpenCV's 2×3 affine matrix.

use folio_core::Similarity2;
use opencv::core::{Mat, Scalar, Size};
use opencv::imgproc;

/// `image` warped by `dst_t_src` onto a `size` canvas: `flags` are OpenCV's interpolation flags
/// (add `WARP_INVERSE_MAP` when the pose maps the output's pixels to the input's), `border` its
/// border mode (constant borders are 0).
pub fn warp_by_pose(image: &Mat, dst_t_src: &Similarity2, size: Size, flags: i32, border: i32) -> opencv::Result<Mat> {
    let rows = dst_t_src.to_rows();
    let affine = Mat::from_slice_2d(&[&rows[0][..], &rows[1][..]])?;
    let mut warped = Mat::default();
    imgproc::warp_affine(image, &mut warped, &affine, size, flags, border, Scalar::all(0.0))?;
    Ok(warped)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core;
    use opencv::prelude::*;

    #[test]
    fn a_translation_moves_a_pixel() {
        let mut image = Mat::zeros(10, 10, core::CV_8UC1).expect("zeros").to_mat().expect("mat");
        *image.at_2d_mut::<u8>(2, 3).expect("pixel") = 255;
        let moved = warp_by_pose(
            &image,
            &Similarity2::translation(4.0, 1.0),
            Size::new(10, 10),
            imgproc::INTER_NEAREST,
            core::BORDER_CONSTANT,
        )
        .expect("warp");
        assert_eq!(*moved.at_2d::<u8>(3, 7).expect("pixel"), 255);
        assert_eq!(*moved.at_2d::<u8>(2, 3).expect("pixel"), 0);
    }
}
