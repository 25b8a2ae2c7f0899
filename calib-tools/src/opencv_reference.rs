//! OpenCV's hand-eye and homography solvers on the same data as Folio's, for the benchmark:
//! `calibrateRobotWorldHandEye` (Shah, Li) and `findHomography` (RANSAC, USAC MAGSAC++).
//!
//! OpenCV's robot-world/hand-eye form is `cTw = cTg · gTb · bTw`. For Folio's eye-to-hand cell
//! (`cam_T_target_i = cam_T_base · base_T_tool_i · tool_T_target`) its "world" is the board,
//! its "gripper" the robot base and its "base" the tool: the inputs are `cam_T_target_i` and
//! `base_T_tool_i`, the outputs `cam_T_base` and `target_T_tool`... as the test below checks.

use crate::error::{CalibError, Result};
use crate::handeye::HandEyeSample;
use folio_core::Rigid3;
use nalgebra::{Matrix3, Point2, Vector3};
use opencv::calib3d::{self, RobotWorldHandEyeCalibrationMethod};
use opencv::core::{Mat, Point2d, Vector};
use opencv::prelude::*;

/// Which of OpenCV's closed forms to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OpenCvHandEyeMethod {
    /// Shah 2013, Kronecker product.
    Shah,
    /// Li 2010, dual quaternions and Kronecker product.
    Li,
}

impl OpenCvHandEyeMethod {
    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Shah => "OpenCV SHAH",
            Self::Li => "OpenCV LI",
        }
    }
}

/// Hand-eye samples converted to OpenCV's input arrays once, so that timing measures the
/// solve and not the conversion.
pub struct OpenCvHandEyeInput {
    r_world2cam: Vector<Mat>,
    t_world2cam: Vector<Mat>,
    r_base2gripper: Vector<Mat>,
    t_base2gripper: Vector<Mat>,
}

/// A rotation and translation as OpenCV matrices (3×3 and 3×1, `f64`).
fn to_mats(transform: &Rigid3) -> Result<(Mat, Mat)> {
    let r = transform.rotation();
    let rows: Vec<[f64; 3]> = (0..3).map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]).collect();
    let t = transform.translation();
    let column: Vec<[f64; 1]> = vec![[t.x], [t.y], [t.z]];
    Ok((Mat::from_slice_2d(&rows)?, Mat::from_slice_2d(&column)?))
}

/// A rigid transform from OpenCV's rotation and translation matrices.
fn from_mats(r: &Mat, t: &Mat) -> Result<Rigid3> {
    let rotation = Matrix3::from_fn(|i, j| r.at_2d::<f64>(i as i32, j as i32).copied().unwrap_or(f64::NAN));
    let translation = Vector3::from_fn(|i, _| t.at_2d::<f64>(i as i32, 0).copied().unwrap_or(f64::NAN));
    Rigid3::try_from_rotation_matrix(rotation, translation)
        .map_err(|e| CalibError::Invalid(format!("OpenCV returned a pose that is not rigid: {e}")))
}

impl OpenCvHandEyeInput {
    /// Converts the samples.
    pub fn new(samples: &[HandEyeSample]) -> Result<Self> {
        let mut input = Self {
            r_world2cam: Vector::new(),
            t_world2cam: Vector::new(),
            r_base2gripper: Vector::new(),
            t_base2gripper: Vector::new(),
        };
        for s in samples {
            let (r, t) = to_mats(&s.cam_t_target)?;
            input.r_world2cam.push(r);
            input.t_world2cam.push(t);
            let (r, t) = to_mats(&s.base_t_tool)?;
            input.r_base2gripper.push(r);
            input.t_base2gripper.push(t);
        }
        Ok(input)
    }

    /// Runs OpenCV's solver: `(base_T_cam, tool_T_target)`.
    pub fn solve(&self, method: OpenCvHandEyeMethod) -> Result<(Rigid3, Rigid3)> {
        let method = match method {
            OpenCvHandEyeMethod::Shah => RobotWorldHandEyeCalibrationMethod::CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
            OpenCvHandEyeMethod::Li => RobotWorldHandEyeCalibrationMethod::CALIB_ROBOT_WORLD_HAND_EYE_LI,
        };
        let (mut r_base2world, mut t_base2world) = (Mat::default(), Mat::default());
        let (mut r_gripper2cam, mut t_gripper2cam) = (Mat::default(), Mat::default());
        calib3d::calibrate_robot_world_hand_eye(
            &self.r_world2cam,
            &self.t_world2cam,
            &self.r_base2gripper,
            &self.t_base2gripper,
            &mut r_base2world,
            &mut t_base2world,
            &mut r_gripper2cam,
            &mut t_gripper2cam,
            method,
        )?;
        let cam_t_base = from_mats(&r_gripper2cam, &t_gripper2cam)?;
        let target_t_tool = from_mats(&r_base2world, &t_base2world)?;
        Ok((cam_t_base.inverse(), target_t_tool.inverse()))
    }
}

/// Which of OpenCV's robust homography estimators to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OpenCvHomographyMethod {
    /// Classic RANSAC with LM refinement.
    Ransac,
    /// USAC with MAGSAC++ scoring.
    UsacMagsac,
}

impl OpenCvHomographyMethod {
    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ransac => "OpenCV RANSAC",
            Self::UsacMagsac => "OpenCV USAC_MAGSAC",
        }
    }
}

/// OpenCV's `findHomography` with the given threshold, confidence and iteration limit.
pub fn opencv_homography(
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    method: OpenCvHomographyMethod,
    threshold_px: f64,
    confidence: f64,
    max_iterations: i32,
) -> Result<Matrix3<f64>> {
    let to_vector = |points: &[Point2<f64>]| {
        points
            .iter()
            .map(|p| Point2d::new(p.x, p.y))
            .collect::<Vector<Point2d>>()
    };
    let flag = match method {
        OpenCvHomographyMethod::Ransac => calib3d::RANSAC,
        OpenCvHomographyMethod::UsacMagsac => calib3d::USAC_MAGSAC,
    };
    let mut mask = Mat::default();
    let h = calib3d::find_homography_ext(
        &to_vector(src),
        &to_vector(dst),
        flag,
        threshold_px,
        &mut mask,
        max_iterations,
        confidence,
    )?;
    if h.rows() != 3 || h.cols() != 3 {
        return Err(CalibError::NoConsensus(format!(
            "{} found no homography",
            method.name()
        )));
    }
    Ok(Matrix3::from_fn(|i, j| {
        h.at_2d::<f64>(i as i32, j as i32).copied().unwrap_or(f64::NAN)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{hand_eye_problem, NoiseLevels};

    /// The frame mapping above is right: on exact data both OpenCV methods give the truth.
    #[test]
    fn opencv_solves_the_eye_to_hand_form_on_exact_data() {
        let problem = hand_eye_problem(12, &NoiseLevels::exact(), 3);
        let input = OpenCvHandEyeInput::new(&problem.samples).unwrap();
        for method in [OpenCvHandEyeMethod::Shah, OpenCvHandEyeMethod::Li] {
            let (base_t_cam, tool_t_target) = input.solve(method).unwrap();
            let cam_error = base_t_cam.inverse().then_after(&problem.base_t_cam);
            let target_error = tool_t_target.inverse().then_after(&problem.tool_t_target);
            assert!(
                cam_error.angle_rad() < 1e-6 && cam_error.translation().norm() < 1e-6,
                "{method:?}"
            );
            assert!(
                target_error.angle_rad() < 1e-6 && target_error.translation().norm() < 1e-6,
                "{method:?}"
            );
        }
    }
}
