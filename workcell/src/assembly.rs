//! The virtual assembly: fragments' cut-outs drawn at their located poses over the template,
//! faded so that what is placed stands out and what is missing still shows.

use crate::WorkcellError;
use folio_core::Similarity2;
use folio_vision::warp::warp_by_pose;
use opencv::core::{self, Mat};
use opencv::imgproc;
use opencv::prelude::*;

/// How much of the template shows under the assembly (the rest is white).
const TEMPLATE_SHARE: f64 = 0.35;

/// `template` (BGR) faded, with each BGRA cut-out drawn over it by its alpha where
/// `template_t_cutout` puts it.
pub fn virtual_assembly(template: &Mat, pieces: &[(Mat, Similarity2)]) -> Result<Mat, WorkcellError> {
    if template.typ() != core::CV_8UC3 {
        return Err(WorkcellError::Invalid(
            "the assembly's template must be 8-bit BGR".into(),
        ));
    }
    let mut canvas = Mat::default();
    template.convert_to(&mut canvas, -1, TEMPLATE_SHARE, 255.0 * (1.0 - TEMPLATE_SHARE))?;
    let size = canvas.size()?;
    for (cutout, template_t_cutout) in pieces {
        if cutout.typ() != core::CV_8UC4 {
            return Err(WorkcellError::Invalid(
                "a cut-out for the assembly must be 8-bit BGRA".into(),
            ));
        }
        let warped = warp_by_pose(
            cutout,
            template_t_cutout,
            size,
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
        )?;
        blend_over(&mut canvas, &warped)?;
    }
    Ok(canvas)
}

/// `canvas` (BGR) with `over` (BGRA) drawn on it by its alpha.
fn blend_over(canvas: &mut Mat, over: &Mat) -> Result<(), WorkcellError> {
    let over = over.data_bytes()?.to_vec();
    for (pixel, source) in canvas.data_bytes_mut()?.chunks_exact_mut(3).zip(over.chunks_exact(4)) {
        let a = f64::from(source[3]) / 255.0;
        for c in 0..3 {
            pixel[c] = (f64::from(source[c]) * a + f64::from(pixel[c]) * (1.0 - a)).round() as u8;
        }
    }
    Ok(())
}
