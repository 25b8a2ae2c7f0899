//! The projector part: the camera → projector homography (`T^C_P` of DESIGN.md) from the
//! point pairs of the projected pattern (`crate::pattern`, whose scene shows it).

use crate::homography::{estimate_homography, HomographyEstimate, HomographyParams};
use crate::pattern::PointPairs;
use crate::{CalibError, Result};
use folio_core::calibration::{CameraPixels, ProjectorCalibration, Provenance};
use folio_core::CameraIntrinsics;
use nalgebra::Point2;

/// The robust estimate of `projector_px ~ H · camera_px` from `pairs` (camera pixels in
/// `src`, projector pixels in `dst`).
pub fn solve_projector(pairs: &PointPairs, params: &HomographyParams) -> Result<HomographyEstimate> {
    let to_points = |v: &[[f64; 2]]| v.iter().map(|&[x, y]| Point2::new(x, y)).collect::<Vec<_>>();
    estimate_homography(&to_points(&pairs.src), &to_points(&pairs.dst), params)
}

/// `pairs` with their camera side undistorted by `intrinsics` (pinhole pixels), for a
/// homography that [`CameraPixels::Undistorted`] marks.
pub fn undistorted_pairs(pairs: &PointPairs, intrinsics: &CameraIntrinsics) -> Result<PointPairs> {
    let src = pairs
        .src
        .iter()
        .map(|&[x, y]| {
            let p = intrinsics
                .pinhole_pixel(Point2::new(x, y))
                .map_err(|e| CalibError::Invalid(e.to_string()))?;
            Ok([p.x, p.y])
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(PointPairs {
        src,
        dst: pairs.dst.clone(),
    })
}

/// The calibration file's projector part of `estimate`, for a projector of `projector_size`
/// pixels, its camera side in `camera_pixels`.
pub fn projector_part(
    estimate: &HomographyEstimate,
    projector_size: [u32; 2],
    camera_pixels: CameraPixels,
    provenance: Provenance,
) -> Result<ProjectorCalibration> {
    if projector_size.contains(&0) {
        return Err(CalibError::Invalid(format!(
            "the projector size {}x{} has no pixels",
            projector_size[0], projector_size[1]
        )));
    }
    Ok(ProjectorCalibration {
        projector_h_camera: homography_rows(estimate),
        camera_pixels,
        projector_size,
        rms_px: estimate.rms_px,
        correspondences: estimate.inliers.len(),
        inliers: estimate.inliers.iter().filter(|&&keep| keep).count(),
        provenance,
    })
}

/// The estimate's matrix, 3×3 row-major.
pub fn homography_rows(estimate: &HomographyEstimate) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| estimate.h[(r, c)]))
}
