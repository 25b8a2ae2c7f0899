//! Camera intrinsics from images of a ChArUco board, and the board's pose in one image.
//!
//! Detection: ArUco markers, then markers the board layout predicts but the detector missed,
//! then OpenCV's ChArUco corner interpolation, then a tight `cornerSubPix` per corner (OpenCV
//! 4.6 stops its own refinement at 0.1 px and leaves up to half a pixel of bias on sharp
//! images; the extra pass removes it).
//!
//! Calibration rejects an image when the board is not found, fewer than [`MIN_CORNERS`]
//! corners are seen, the corners are collinear, or its size differs from the first image's.
//! Then each image is judged by *leave-one-out*: the camera is calibrated on all the other
//! images, the image's board pose is fitted with those intrinsics, and its RMS reprojection
//! error is taken. An image whose error exceeds `max(3 × median, median + 0.5 px)` is rejected
//! as an outlier (another camera or zoom, a bent board, motion blur, a misdetection). Judging
//! by in-sample residuals instead lets a consistent outlier (a zoomed image) pull the focal
//! length towards itself and hide behind a small residual. Up to [`MAX_REJECTION_ROUNDS`]
//! rounds; the final calibration uses the images kept. With [`MIN_IMAGES`] images or fewer
//! left, nothing can be judged and all are kept.
//!
//! All five distortion coefficients are estimated (OpenCV's default model).

use crate::board::BoardSpec;
use crate::error::{CalibError, Result};
use folio_core::calibration::{CameraCalibration, Provenance};
use folio_core::image_limits::read_image_file;
use folio_core::{CameraIntrinsics, Rigid3};
use nalgebra::{Matrix3, Point2, Point3, Vector3};
use opencv::aruco::{self, Board, CharucoBoard, DetectorParameters, Dictionary};
use opencv::core::{self, Mat, Point2f, Point3d, Ptr, Size, TermCriteria, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgcodecs, imgproc};
use std::path::Path;

/// Fewest ChArUco corners for an image to take part in a calibration or a pose estimate.
pub const MIN_CORNERS: usize = 6;

/// Fewest usable images for a calibration.
pub const MIN_IMAGES: usize = 3;

/// An image is an outlier when its RMS exceeds this multiple of the median RMS ...
pub const OUTLIER_MEDIAN_FACTOR: f64 = 3.0;

/// ... and also exceeds the median by this much, in pixels (so that a set of excellent images
/// with a 0.05 px median does not reject one at 0.2 px).
pub const OUTLIER_MARGIN_PX: f64 = 0.5;

/// Rounds of outlier rejection: a strong outlier inflates the others' errors and can hide a
/// weaker one, which the next round, without it, finds.
pub const MAX_REJECTION_ROUNDS: usize = 3;

/// A corner is interpolated only where this many of the markers next to it are found.
const MIN_ADJACENT_MARKERS: i32 = 2;

/// Smallest half-width of the corner refinement window, pixels.
const MIN_REFINE_HALF_WINDOW: i32 = 2;

/// Largest half-width of the corner refinement window, pixels.
const MAX_REFINE_HALF_WINDOW: i32 = 10;

/// The ChArUco corners found in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct CharucoCorners {
    /// ArUco markers of the board recognised.
    pub markers: usize,
    /// Corner ids (see [`BoardSpec::corner_points`]), one per pixel.
    pub ids: Vec<i32>,
    /// Corner positions, pixels (DESIGN.md convention).
    pub pixels: Vec<Point2<f64>>,
}

/// Finds one board's ChArUco corners in images.
pub struct CharucoDetector {
    spec: BoardSpec,
    board: Ptr<CharucoBoard>,
    layout: Ptr<Board>,
    dictionary: Ptr<Dictionary>,
    parameters: Ptr<DetectorParameters>,
}

impl CharucoDetector {
    /// A detector for the board `spec` describes (validated).
    pub fn new(spec: &BoardSpec) -> Result<Self> {
        Ok(Self {
            spec: spec.clone(),
            board: spec.opencv_board()?,
            layout: spec.opencv_board()?.into(),
            dictionary: spec.opencv_dictionary()?,
            parameters: DetectorParameters::create()?,
        })
    }

    /// The board this detector looks for.
    pub fn spec(&self) -> &BoardSpec {
        &self.spec
    }

    /// The board's corners in an 8-bit gray, BGR or BGRA image; none found is not an error.
    pub fn detect(&self, image: &Mat) -> Result<CharucoCorners> {
        let gray = to_gray(image)?;
        let (marker_corners, marker_ids) = self.detect_markers(&gray)?;
        let markers = marker_ids.len();
        let mut corners = Vector::<Point2f>::new();
        let mut ids = Vector::<i32>::new();
        if markers > 0 {
            aruco::interpolate_corners_charuco(
                &marker_corners,
                &marker_ids,
                &gray,
                &self.board,
                &mut corners,
                &mut ids,
                &core::no_array(),
                &core::no_array(),
                MIN_ADJACENT_MARKERS,
            )?;
        }
        let mut found = CharucoCorners {
            markers,
            ids: Vec::new(),
            pixels: Vec::new(),
        };
        for (id, corner) in ids.iter().zip(corners.iter()) {
            if let Some(refined) = refine_corner(&gray, corner, &marker_corners)? {
                found.ids.push(id);
                found.pixels.push(refined);
            }
        }
        Ok(found)
    }

    /// Whether the corners with these ids all lie on one line of the board.
    pub fn collinear(&self, ids: &[i32]) -> Result<bool> {
        Ok(aruco::test_charuco_corners_collinear(
            &self.board,
            &Vector::from_slice(ids),
        )?)
    }

    /// The board's markers: those the detector finds, plus those the board layout predicts.
    fn detect_markers(&self, gray: &Mat) -> Result<(Vector<Vector<Point2f>>, Vector<i32>)> {
        let mut corners = Vector::<Vector<Point2f>>::new();
        let mut ids = Vector::<i32>::new();
        let mut rejected = Vector::<Vector<Point2f>>::new();
        aruco::detect_markers(
            gray,
            &self.dictionary,
            &mut corners,
            &mut ids,
            &self.parameters,
            &mut rejected,
        )?;
        if !ids.is_empty() {
            aruco::refine_detected_markers_def(gray, &self.layout, &mut corners, &mut ids, &mut rejected)?;
        }
        Ok((corners, ids))
    }
}

/// Reads an image file as 8-bit gray, within the limits of `folio_core::image_limits`; errors
/// name the file.
pub fn load_gray(path: &Path) -> Result<Mat> {
    let bytes = read_image_file(path).map_err(|e| CalibError::Invalid(e.to_string()))?;
    let image = imgcodecs::imdecode(&Vector::<u8>::from_slice(&bytes), imgcodecs::IMREAD_GRAYSCALE);
    match image {
        Ok(image) if !image.empty() => Ok(image),
        _ => Err(CalibError::Invalid(format!(
            "cannot read image {}: not an image format OpenCV can decode",
            path.display()
        ))),
    }
}

/// The image as 8-bit gray (a copy when it is colour).
fn to_gray(image: &Mat) -> Result<Mat> {
    if image.empty() {
        return Err(CalibError::Invalid("the image is empty".into()));
    }
    let code = match image.typ() {
        core::CV_8UC1 => return Ok(image.try_clone()?),
        core::CV_8UC3 => imgproc::COLOR_BGR2GRAY,
        core::CV_8UC4 => imgproc::COLOR_BGRA2GRAY,
        other => {
            return Err(CalibError::Invalid(format!(
                "image type {other} is not 8-bit gray, BGR or BGRA"
            )))
        }
    };
    let mut gray = Mat::default();
    imgproc::cvt_color_def(image, &mut gray, code)?;
    Ok(gray)
}

/// Refines one interpolated corner with a window that stays clear of the marker corners
/// around it; `None` when the refinement runs off (the corner is then not trusted).
fn refine_corner(gray: &Mat, corner: Point2f, markers: &Vector<Vector<Point2f>>) -> Result<Option<Point2<f64>>> {
    let nearest_marker = markers
        .iter()
        .flat_map(|quad| quad.to_vec())
        .map(|p| ((p.x - corner.x).powi(2) + (p.y - corner.y).powi(2)).sqrt())
        .fold(f32::INFINITY, f32::min);
    // Half the distance to the nearest marker corner keeps that corner out of the window.
    let half = ((nearest_marker / 2.0).floor() as i32).clamp(MIN_REFINE_HALF_WINDOW, MAX_REFINE_HALF_WINDOW);
    let mut refined = Vector::<Point2f>::from_slice(&[corner]);
    let criteria = TermCriteria::new(core::TermCriteria_COUNT + core::TermCriteria_EPS, 100, 1e-4)?;
    imgproc::corner_sub_pix(gray, &mut refined, Size::new(half, half), Size::new(-1, -1), criteria)?;
    let moved = refined.get(0)?;
    let shift = ((moved.x - corner.x).powi(2) + (moved.y - corner.y).powi(2)).sqrt();
    Ok((shift.is_finite() && shift <= half as f32).then(|| Point2::new(f64::from(moved.x), f64::from(moved.y))))
}

/// The result of a calibration: what the calibration file's camera section holds, less the
/// provenance.
#[derive(Debug, Clone, PartialEq)]
pub struct IntrinsicsCalibration {
    /// The camera, distortion in OpenCV's order `k1 k2 p1 p2 k3`.
    pub intrinsics: CameraIntrinsics,
    /// RMS reprojection error over all corners of the kept images, pixels.
    pub rms_px: f64,
    /// Each kept image, in input order, with its RMS reprojection error.
    pub per_image_rms_px: Vec<(String, f64)>,
    /// Each rejected image, in input order, with the reason.
    pub rejected: Vec<(String, String)>,
}

impl IntrinsicsCalibration {
    /// The calibration file's camera section.
    pub fn into_camera_calibration(self, provenance: Provenance) -> CameraCalibration {
        CameraCalibration {
            intrinsics: self.intrinsics,
            rms_px: self.rms_px,
            per_image_rms_px: self.per_image_rms_px,
            rejected: self.rejected,
            provenance,
        }
    }
}

/// One image's corners, kept for the calibration.
struct View {
    /// Position of the image in input order.
    index: usize,
    name: String,
    corners: CharucoCorners,
}

/// Collects board images one at a time (so a large set need not be in memory at once), then
/// calibrates.
pub struct Calibrator {
    detector: CharucoDetector,
    image_size: Option<Size>,
    views: Vec<View>,
    /// Rejected images with their position in input order, to report them in that order.
    rejected: Vec<(usize, String, String)>,
    seen: usize,
}

impl Calibrator {
    /// A calibrator for the board `spec` describes.
    pub fn new(spec: &BoardSpec) -> Result<Self> {
        Ok(Self {
            detector: CharucoDetector::new(spec)?,
            image_size: None,
            views: Vec::new(),
            rejected: Vec::new(),
            seen: 0,
        })
    }

    /// Detects the board in one image. Returns the number of corners used, or the reason the
    /// image is rejected; errors only when the image itself cannot be processed.
    pub fn add_image(&mut self, name: &str, image: &Mat) -> Result<Result<usize, String>> {
        self.seen += 1;
        let verdict = self.judge(image)?;
        match &verdict {
            Ok(corners) => {
                self.views.push(View {
                    index: self.seen - 1,
                    name: name.to_owned(),
                    corners: corners.clone(),
                });
            }
            Err(reason) => self.rejected.push((self.seen - 1, name.to_owned(), reason.clone())),
        }
        Ok(verdict.map(|corners| corners.ids.len()))
    }

    /// The corners of an image fit for calibration, or why it is not.
    fn judge(&mut self, image: &Mat) -> Result<Result<CharucoCorners, String>> {
        let size = image.size()?;
        let first = *self.image_size.get_or_insert(size);
        if size != first {
            return Ok(Err(format!(
                "image size {}x{} differs from the first image's {}x{}",
                size.width, size.height, first.width, first.height
            )));
        }
        let corners = self.detector.detect(image)?;
        if corners.markers == 0 {
            return Ok(Err(format!(
                "board not found (no {} markers detected)",
                self.detector.spec().dictionary
            )));
        }
        if corners.ids.len() < MIN_CORNERS {
            return Ok(Err(format!(
                "too few corners: {} detected, at least {MIN_CORNERS} needed",
                corners.ids.len()
            )));
        }
        if self.detector.collinear(&corners.ids)? {
            return Ok(Err("the detected corners lie on one line".into()));
        }
        Ok(Ok(corners))
    }

    /// Judges every image by the calibration of the others, rejects the outliers (up to
    /// [`MAX_REJECTION_ROUNDS`] rounds), and calibrates on the rest.
    pub fn finish(mut self) -> Result<IntrinsicsCalibration> {
        let size = self.image_size.unwrap_or_default();
        let mut kept = std::mem::take(&mut self.views);
        for _ in 0..MAX_REJECTION_ROUNDS {
            let before = kept.len();
            kept = self.reject_outliers(kept, size)?;
            if kept.len() == before {
                break;
            }
        }
        let result = calibrate_views(&self.detector, &kept.iter().collect::<Vec<_>>(), size)?;
        self.rejected.sort_by_key(|(order, _, _)| *order);
        Ok(IntrinsicsCalibration {
            intrinsics: intrinsics_from(&result, size)?,
            rms_px: result.rms,
            per_image_rms_px: kept.into_iter().map(|v| v.name).zip(result.per_view_rms).collect(),
            rejected: self
                .rejected
                .into_iter()
                .map(|(_, name, reason)| (name, reason))
                .collect(),
        })
    }

    /// One round of outlier rejection: records the outliers among `views`, returns the rest.
    fn reject_outliers(&mut self, views: Vec<View>, size: Size) -> Result<Vec<View>> {
        let errors = leave_one_out_errors(&self.detector, &views, size)?;
        let (limit, median) = (outlier_limit(&errors), median(&errors));
        let mut kept = Vec::with_capacity(views.len());
        for (view, error) in views.into_iter().zip(&errors) {
            if *error > limit {
                let reason = format!(
                    "outlier: RMS {error:.2} px under the other images' calibration, above the limit {limit:.2} px \
                     (max of {OUTLIER_MEDIAN_FACTOR} × median {median:.2} px, median + {OUTLIER_MARGIN_PX} px)"
                );
                self.rejected.push((view.index, view.name, reason));
            } else {
                kept.push(view);
            }
        }
        Ok(kept)
    }
}

/// Each view's RMS reprojection error when its pose is fitted with the intrinsics calibrated
/// from all the other views: a bad view cannot hide by pulling the intrinsics towards itself.
/// All zeros (nothing judged) when too few views are left without one; a view without which
/// the others give no plausible camera counts as fitting (it is needed); a view whose pose
/// cannot be fitted counts as infinitely bad.
fn leave_one_out_errors(detector: &CharucoDetector, views: &[View], size: Size) -> Result<Vec<f64>> {
    if views.len() <= MIN_IMAGES {
        return Ok(vec![0.0; views.len()]);
    }
    let mut errors = Vec::with_capacity(views.len());
    for (i, view) in views.iter().enumerate() {
        let others: Vec<&View> = views
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, v)| v)
            .collect();
        let camera = match intrinsics_from(&calibrate_views(detector, &others, size)?, size) {
            Ok(camera) => camera,
            Err(CalibError::Degenerate(_)) => {
                errors.push(0.0);
                continue;
            }
            Err(other) => return Err(other),
        };
        let fit = solve_pose(&view.corners, detector.spec(), &camera);
        errors.push(fit.map_or(f64::INFINITY, |pose| pose.rms_px));
    }
    Ok(errors)
}

/// The RMS above which an image is an outlier; see the module documentation.
pub fn outlier_limit(per_image_rms: &[f64]) -> f64 {
    let median = median(per_image_rms);
    (OUTLIER_MEDIAN_FACTOR * median).max(median + OUTLIER_MARGIN_PX)
}

/// The median of a non-empty slice (mean of the middle two for an even length); 0 if empty.
fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    match sorted.len() {
        0 => 0.0,
        n if n % 2 == 1 => sorted[n / 2],
        n => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
    }
}

/// OpenCV's calibration on some views.
struct CalibrationRun {
    camera_matrix: Mat,
    distortion: Mat,
    rms: f64,
    per_view_rms: Vec<f64>,
}

/// Runs OpenCV's ChArUco calibration (all five distortion coefficients free).
fn calibrate_views(detector: &CharucoDetector, views: &[&View], size: Size) -> Result<CalibrationRun> {
    if views.len() < MIN_IMAGES {
        return Err(CalibError::TooFew {
            what: "usable board images",
            got: views.len(),
            need: MIN_IMAGES,
        });
    }
    let mut corners = Vector::<Vector<Point2f>>::new();
    let mut ids = Vector::<Vector<i32>>::new();
    for view in views.iter() {
        let pixels = view.corners.pixels.iter().map(|p| Point2f::new(p.x as f32, p.y as f32));
        corners.push(pixels.collect());
        ids.push(Vector::from_slice(&view.corners.ids));
    }
    let (mut camera_matrix, mut distortion) = (Mat::default(), Mat::default());
    let (mut rvecs, mut tvecs) = (Vector::<Mat>::new(), Vector::<Mat>::new());
    let (mut std_intrinsics, mut std_extrinsics, mut per_view) = (Mat::default(), Mat::default(), Mat::default());
    let rms = aruco::calibrate_camera_charuco_extended(
        &corners,
        &ids,
        &detector.board,
        size,
        &mut camera_matrix,
        &mut distortion,
        &mut rvecs,
        &mut tvecs,
        &mut std_intrinsics,
        &mut std_extrinsics,
        &mut per_view,
        std::env::var("FOLIO_CALIB_FLAGS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0),
        TermCriteria::new(core::TermCriteria_COUNT + core::TermCriteria_EPS, 30, f64::EPSILON)?,
    )?;
    let per_view_rms = (0..views.len())
        .map(|i| Ok(*per_view.at::<f64>(i32::try_from(i).unwrap_or(i32::MAX))?))
        .collect::<Result<Vec<f64>>>()?;
    if !rms.is_finite() || per_view_rms.iter().any(|e| !e.is_finite()) {
        return Err(CalibError::NotFinite("the calibration's reprojection error".into()));
    }
    Ok(CalibrationRun {
        camera_matrix,
        distortion,
        rms,
        per_view_rms,
    })
}

/// Core's intrinsics from OpenCV's camera matrix and distortion vector, validated.
fn intrinsics_from(run: &CalibrationRun, size: Size) -> Result<CameraIntrinsics> {
    let k = |r, c| -> Result<f64> { Ok(*run.camera_matrix.at_2d::<f64>(r, c)?) };
    let coefficients = run.distortion.total();
    if coefficients < 5 {
        return Err(CalibError::Invalid(format!(
            "OpenCV returned {coefficients} distortion coefficients, expected 5"
        )));
    }
    let mut distortion = [0.0; 5];
    for (i, d) in distortion.iter_mut().enumerate() {
        *d = *run.distortion.at::<f64>(i as i32)?;
    }
    let intrinsics = CameraIntrinsics {
        width: u32::try_from(size.width).unwrap_or(0),
        height: u32::try_from(size.height).unwrap_or(0),
        fx: k(0, 0)?,
        fy: k(1, 1)?,
        cx: k(0, 2)?,
        cy: k(1, 2)?,
        distortion,
    };
    intrinsics
        .validate()
        .map_err(|e| CalibError::Degenerate(format!("the calibration gave an implausible camera: {e}")))?;
    Ok(intrinsics)
}

/// The board's pose in one image, and its corners in the camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardPose {
    /// The board frame in the camera frame (`p_cam = cam_T_target · p_target`).
    pub cam_t_target: Rigid3,
    /// Ids of the corners detected.
    pub ids: Vec<i32>,
    /// Those corners in the camera frame, metres.
    pub points_cam: Vec<Point3<f64>>,
    /// RMS reprojection error of the pose, pixels.
    pub rms_px: f64,
}

/// Detects the board in one image and estimates its pose with known intrinsics.
pub fn board_pose(image: &Mat, spec: &BoardSpec, intrinsics: &CameraIntrinsics) -> Result<BoardPose> {
    intrinsics.validate().map_err(|e| CalibError::Invalid(e.to_string()))?;
    let size = image.size()?;
    if (size.width, size.height) != (intrinsics.width as i32, intrinsics.height as i32) {
        return Err(CalibError::Invalid(format!(
            "the image is {}x{} but the intrinsics are for {}x{}",
            size.width, size.height, intrinsics.width, intrinsics.height
        )));
    }
    let detector = CharucoDetector::new(spec)?;
    let corners = detector.detect(image)?;
    if corners.ids.len() < MIN_CORNERS {
        return Err(CalibError::TooFew {
            what: "ChArUco corners detected",
            got: corners.ids.len(),
            need: MIN_CORNERS,
        });
    }
    if detector.collinear(&corners.ids)? {
        return Err(CalibError::Degenerate("the detected corners lie on one line".into()));
    }
    solve_pose(&corners, spec, intrinsics)
}

/// The detected chessboard corners in the camera frame (metres): [`board_pose`]'s points.
pub fn board_points_in_camera(
    image: &Mat,
    spec: &BoardSpec,
    intrinsics: &CameraIntrinsics,
) -> Result<Vec<Point3<f64>>> {
    Ok(board_pose(image, spec, intrinsics)?.points_cam)
}

/// `solvePnP` on the detected corners, then the corners moved into the camera frame.
fn solve_pose(corners: &CharucoCorners, spec: &BoardSpec, intrinsics: &CameraIntrinsics) -> Result<BoardPose> {
    let board_points = spec.corner_points();
    let target: Vec<Point3<f64>> = corners
        .ids
        .iter()
        .map(|&id| {
            usize::try_from(id)
                .ok()
                .and_then(|i| board_points.get(i).copied())
                .ok_or_else(|| CalibError::Invalid(format!("OpenCV reported corner id {id}, not on the board")))
        })
        .collect::<Result<_>>()?;
    let object: Vector<Point3d> = target.iter().map(|p| Point3d::new(p.x, p.y, p.z)).collect();
    let pixels: Vector<core::Point2d> = corners.pixels.iter().map(|p| core::Point2d::new(p.x, p.y)).collect();
    let (camera_matrix, distortion) = opencv_camera(intrinsics)?;
    let (mut rvec, mut tvec) = (Mat::default(), Mat::default());
    let solved = calib3d::solve_pnp(
        &object,
        &pixels,
        &camera_matrix,
        &distortion,
        &mut rvec,
        &mut tvec,
        false,
        calib3d::SOLVEPNP_ITERATIVE,
    )?;
    if !solved {
        return Err(CalibError::NoConsensus("solvePnP found no board pose".into()));
    }
    let cam_t_target = rigid_from_opencv(&rvec, &tvec)?;
    let rms_px = reprojection_rms(&target, &corners.pixels, &cam_t_target, intrinsics);
    Ok(BoardPose {
        points_cam: target.iter().map(|p| cam_t_target.apply(p)).collect(),
        cam_t_target,
        ids: corners.ids.clone(),
        rms_px,
    })
}

/// OpenCV's camera matrix and distortion vector for core's intrinsics.
fn opencv_camera(intrinsics: &CameraIntrinsics) -> Result<(Mat, Mat)> {
    let CameraIntrinsics { fx, fy, cx, cy, .. } = *intrinsics;
    let camera_matrix = Mat::from_slice_2d(&[[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])?;
    let distortion = Mat::from_slice_2d(&[intrinsics.distortion])?;
    Ok((camera_matrix, distortion))
}

/// A rigid transform from OpenCV's rotation vector and translation.
fn rigid_from_opencv(rvec: &Mat, tvec: &Mat) -> Result<Rigid3> {
    let mut rotation = Mat::default();
    calib3d::rodrigues_def(rvec, &mut rotation)?;
    let mut r = Matrix3::zeros();
    for row in 0..3 {
        for col in 0..3 {
            r[(row, col)] = *rotation.at_2d::<f64>(row as i32, col as i32)?;
        }
    }
    let t = Vector3::new(*tvec.at::<f64>(0)?, *tvec.at::<f64>(1)?, *tvec.at::<f64>(2)?);
    if !t.iter().chain(r.iter()).all(|v| v.is_finite()) {
        return Err(CalibError::NotFinite("the board pose".into()));
    }
    Rigid3::try_from_rotation_matrix(r, t).map_err(|e| CalibError::Degenerate(format!("board pose: {e}")))
}

/// RMS distance between the detected pixels and the board points projected with the pose.
fn reprojection_rms(target: &[Point3<f64>], pixels: &[Point2<f64>], pose: &Rigid3, camera: &CameraIntrinsics) -> f64 {
    let squared: f64 = target
        .iter()
        .zip(pixels)
        .map(|(p, pixel)| {
            camera
                .project(&pose.apply(p).coords)
                .map_or(f64::INFINITY, |q| (q - pixel).norm_squared())
        })
        .sum();
    (squared / target.len().max(1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outlier_limit_follows_the_documented_rule() {
        assert!((outlier_limit(&[0.1, 0.2, 0.3]) - 0.7).abs() < 1e-12);
        assert!((outlier_limit(&[1.0, 2.0, 3.0, 4.0]) - 7.5).abs() < 1e-12);
    }

    #[test]
    fn a_blank_image_has_no_corners() {
        let detector = CharucoDetector::new(&BoardSpec::default()).unwrap();
        let blank = Mat::new_rows_cols_with_default(480, 640, core::CV_8UC1, core::Scalar::all(255.0)).unwrap();
        let found = detector.detect(&blank).unwrap();
        assert_eq!((found.markers, found.ids.len()), (0, 0));
    }

    #[test]
    fn a_float_image_is_refused() {
        let detector = CharucoDetector::new(&BoardSpec::default()).unwrap();
        let image = Mat::new_rows_cols_with_default(10, 10, core::CV_32FC1, core::Scalar::all(0.0)).unwrap();
        assert!(detector.detect(&image).unwrap_err().to_string().contains("not 8-bit"));
    }
}
