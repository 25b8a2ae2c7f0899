//! Synthetic calibration data with known truth: the benchmark's and the tests' input. The
//! geometry is that of the Folio cell (a camera about 0.9 m above a UR3's table, a projector
//! covering the table); the noise and outlier levels are parameters.

use crate::error::{CalibError, Result};
use crate::handeye::HandEyeSample;
use crate::homography;
use folio_core::Rigid3;
use nalgebra::{Matrix3, Point2, Rotation3, Vector3};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Noise and outlier levels of synthetic data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseLevels {
    /// Rotation noise of each pose, degrees (1σ per axis of the rotation vector).
    pub rotation_deg: f64,
    /// Translation noise of each pose, millimetres (1σ per axis).
    pub translation_mm: f64,
    /// Corner detection noise, pixels (1σ per axis).
    pub corner_px: f64,
    /// Share of samples or correspondences replaced by gross outliers.
    pub outlier_share: f64,
}

impl NoiseLevels {
    /// The levels of the calibration issue's acceptance test: 0.1°, 0.5 mm, 0.3 px, 10 %.
    pub fn realistic() -> Self {
        Self {
            rotation_deg: 0.1,
            translation_mm: 0.5,
            corner_px: 0.3,
            outlier_share: 0.1,
        }
    }

    /// No noise and no outliers.
    pub fn exact() -> Self {
        Self {
            rotation_deg: 0.0,
            translation_mm: 0.0,
            corner_px: 0.0,
            outlier_share: 0.0,
        }
    }
}

/// Hand-eye samples and the truth they were made from.
#[derive(Debug, Clone)]
pub struct SyntheticHandEye {
    /// The noisy samples.
    pub samples: Vec<HandEyeSample>,
    /// The true camera pose in the base frame.
    pub base_t_cam: Rigid3,
    /// The true board pose on the tool.
    pub tool_t_target: Rigid3,
    /// Indices of the samples made gross outliers.
    pub outliers: Vec<usize>,
}

/// Point correspondences between camera and projector and the true homography.
#[derive(Debug, Clone)]
pub struct SyntheticHomography {
    /// Camera pixels as detected (noisy; some gross outliers).
    pub src: Vec<Point2<f64>>,
    /// Projector pixels of the pattern corners (exact).
    pub dst: Vec<Point2<f64>>,
    /// Camera pixels without noise, for measuring an estimate against the truth.
    pub src_true: Vec<Point2<f64>>,
    /// The true `projector_H_camera`.
    pub projector_h_camera: Matrix3<f64>,
    /// Indices of the correspondences made gross outliers.
    pub outliers: Vec<usize>,
}

/// A Gaussian sampler; a zero standard deviation gives zeros.
fn gaussian(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    Normal::new(0.0, sigma).map_or(0.0, |normal| normal.sample(rng))
}

/// A random perturbation applied in the pose's own frame (right multiplication): pose
/// estimation's rotation noise does not move the board origin.
fn perturbation(rng: &mut ChaCha8Rng, rotation_deg: f64, translation_mm: f64) -> Rigid3 {
    let mut draw = |sigma: f64| Vector3::new(gaussian(rng, sigma), gaussian(rng, sigma), gaussian(rng, sigma));
    let rotation = draw(rotation_deg.to_radians());
    let translation = draw(translation_mm * 1e-3);
    Rigid3::from_rotation_vector(rotation, translation)
}

/// `count` distinct indices out of `len`, for the outliers.
fn outlier_indices(rng: &mut ChaCha8Rng, len: usize, share: f64) -> Vec<usize> {
    let count = (len as f64 * share).round() as usize;
    let mut indices = rand::seq::index::sample(rng, len, count.min(len)).into_vec();
    indices.sort_unstable();
    indices
}

/// `count` robot poses holding the board under the camera, tilted up to ±30° about the tool's x
/// and y and turned up to ±60° about its z, with the given noise and outliers.
pub fn hand_eye_problem(count: usize, noise: &NoiseLevels, seed: u64) -> SyntheticHandEye {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let looking_down = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let base_t_cam = Rigid3::from_parts(
        Rotation3::from_euler_angles(0.02, -0.03, 1.6) * looking_down,
        Vector3::new(0.32, 0.05, 0.93),
    );
    let tool_t_target =
        Rigid3::from_rotation_vector(Vector3::new(0.05, -0.04, 0.3), Vector3::new(0.012, -0.021, 0.046));
    let outliers = outlier_indices(&mut rng, count, noise.outlier_share);
    let samples = (0..count)
        .map(|i| {
            let tilt = Rotation3::from_euler_angles(
                rng.gen_range(-0.52..0.52),
                rng.gen_range(-0.52..0.52),
                rng.gen_range(-1.05..1.05),
            );
            let position = Vector3::new(
                rng.gen_range(0.22..0.38),
                rng.gen_range(-0.10..0.10),
                rng.gen_range(0.18..0.32),
            );
            let base_t_tool = Rigid3::from_parts(looking_down * tilt, position);
            let cam_t_target = base_t_cam.inverse().then_after(&base_t_tool).then_after(&tool_t_target);
            let measured_tool =
                base_t_tool.then_after(&perturbation(&mut rng, noise.rotation_deg, noise.translation_mm));
            let mut measured_target =
                cam_t_target.then_after(&perturbation(&mut rng, noise.rotation_deg, noise.translation_mm));
            if outliers.contains(&i) {
                measured_target = measured_target.then_after(&gross_pose_error(&mut rng));
            }
            HandEyeSample {
                base_t_tool: measured_tool,
                cam_t_target: measured_target,
            }
        })
        .collect();
    SyntheticHandEye {
        samples,
        base_t_cam,
        tool_t_target,
        outliers,
    }
}

/// A wrong board pose: 5° to 30° off about a random axis and 2 to 10 cm away, as when pose
/// estimation latches onto a flipped or partly seen board.
fn gross_pose_error(rng: &mut ChaCha8Rng) -> Rigid3 {
    let direction = |rng: &mut ChaCha8Rng| {
        let v = Vector3::new(gaussian(rng, 1.0), gaussian(rng, 1.0), gaussian(rng, 1.0));
        v / v.norm().max(1e-9)
    };
    let angle = rng.gen_range(5.0_f64..30.0).to_radians();
    let distance = rng.gen_range(0.02..0.10);
    let axis = direction(rng);
    Rigid3::from_rotation_vector(axis * angle, direction(rng) * distance)
}

/// A camera of `camera_size` looking at a projector pattern of `grid` corners (columns, rows)
/// spread over a 1920×1080 projector image: a perspective view of the table, detection noise
/// on the camera side, and gross outliers anywhere in the camera image.
pub fn homography_problem(grid: (usize, usize), noise: &NoiseLevels, seed: u64) -> Result<SyntheticHomography> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let camera_size = (1280.0, 720.0);
    let projector_corners = [(0.0, 0.0), (1919.0, 0.0), (1919.0, 1079.0), (0.0, 1079.0)];
    let camera_quad = [(180.0, 110.0), (1090.0, 95.0), (1160.0, 650.0), (130.0, 610.0)];
    let mut jitter = || rng.gen_range(-40.0..40.0);
    let camera_corners: Vec<Point2<f64>> = camera_quad
        .iter()
        .map(|&(x, y)| Point2::new(x + jitter(), y + jitter()))
        .collect();
    let projector: Vec<Point2<f64>> = projector_corners.iter().map(|&(x, y)| Point2::new(x, y)).collect();
    let projector_h_camera = homography::direct_linear_transform(&camera_corners, &projector)?;
    let camera_h_projector = projector_h_camera
        .try_inverse()
        .ok_or_else(|| CalibError::Degenerate("the synthetic homography is singular".into()))?;
    let (cols, rows) = grid;
    let margin = 120.0;
    let dst: Vec<Point2<f64>> = (0..rows)
        .flat_map(|r| {
            (0..cols).map(move |c| {
                Point2::new(
                    margin + (1919.0 - 2.0 * margin) * c as f64 / (cols.max(2) - 1) as f64,
                    margin + (1079.0 - 2.0 * margin) * r as f64 / (rows.max(2) - 1) as f64,
                )
            })
        })
        .collect();
    let src_true: Vec<Point2<f64>> = dst
        .iter()
        .map(|p| homography::transfer(&camera_h_projector, p))
        .collect();
    let outliers = outlier_indices(&mut rng, dst.len(), noise.outlier_share);
    let src = src_true
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if outliers.contains(&i) {
                Point2::new(rng.gen_range(0.0..camera_size.0), rng.gen_range(0.0..camera_size.1))
            } else {
                Point2::new(
                    p.x + gaussian(&mut rng, noise.corner_px),
                    p.y + gaussian(&mut rng, noise.corner_px),
                )
            }
        })
        .collect();
    Ok(SyntheticHomography {
        src,
        dst,
        src_true,
        projector_h_camera,
        outliers,
    })
}
