//! The cell calibrated from its camera's images only, through the library routines a real
//! cell uses (`folio_calib::parts`), and each result measured against the world's truth.
//!
//! 1. The robot carries the ChArUco target through [`VIEWS`] poses around its base; each
//!    frame gives the intrinsics (all views) and a hand-eye sample (its RTDE pose).
//! 2. With the target taken off, a frame of the mat gives the table plane and frame.
//! 3. The projector shows its pattern in a dimmed room; the camera's corners, undistorted
//!    with the intrinsics just found, give the camera → projector homography.

use crate::layout::CellLayout;
use crate::pipeline::TableSite;
use crate::world::World;
use crate::WorkcellError;
use folio_calib::board::BoardSpec;
use folio_calib::handeye::HandEyeParams;
use folio_calib::homography::transfer;
use folio_calib::homography::HomographyParams;
use folio_calib::parts::camera::calibrate_camera;
use folio_calib::parts::projector::{projector_part, solve_projector, undistorted_pairs};
use folio_calib::parts::robot::{assemble_samples, solve_robot};
use folio_calib::parts::table::fit_table_to_board;
use folio_calib::pattern::{detect_pattern_pairs, ProjectorPattern};
use folio_calib::provenance::provenance_of;
use folio_core::calibration::CameraPixels;
use folio_core::job::{CancelToken, Progress};
use folio_core::overlay::{Message, Reply, Scene};
use folio_core::overlay_client::OverlayClient;
use folio_core::rigid::rotation_vector;
use folio_core::ur_pose::UrPose;
use folio_core::{CalibrationFile, Rigid3};
use folio_robot::motion::arm::{Arm, CellAddresses};
use folio_robot::motion::limits::MotionLimits;
use folio_robot::motion::path::{CheckedPath, Waypoint};
use folio_vision::frame_source::FrameSource;
use folio_vision::images::to_gray;
use nalgebra::{Point2, Point3, Rotation3, Vector3};
use opencv::core::Mat;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::time::Duration;

/// Target poses the robot shows the camera.
pub const VIEWS: usize = 20;

/// The room's light while the projector's pattern is captured (dimmed, as in a real cell).
const DIMMED: f64 = 0.25;

/// The working light.
const WORKING_LIGHT: f64 = 1.0;

/// How long connecting to the arm may take.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// Speed and acceleration of the moves between views.
const VIEW_SPEED: f64 = 0.25;
const VIEW_ACCELERATION: f64 = 1.0;

/// The calibration and how far each part is from the truth.
#[derive(Debug, Clone)]
pub struct CalibrationRun {
    /// What a real cell would save.
    pub file: CalibrationFile,
    /// Its errors against the world.
    pub check: CalibrationCheck,
}

/// Each calibrated part against the truth (the targets in brackets).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CalibrationCheck {
    /// Views of the target used for the intrinsics, of [`VIEWS`].
    pub views_used: usize,
    /// Reprojection RMS of the intrinsics fit, pixels (≤ 0.3).
    pub reprojection_rms_px: f64,
    /// The larger of the focal lengths' relative errors, per cent (≤ 0.5).
    pub focal_error_pct: f64,
    /// Largest error of the camera → projector mapping over the whole projector frame,
    /// projector pixels (≤ 0.5).
    pub projector_max_px: f64,
    /// RMS of the same, projector pixels.
    pub projector_rms_px: f64,
    /// `base_T_cam`'s translation error, millimetres (≤ 0.5).
    pub base_t_cam_mm: f64,
    /// `base_T_cam`'s rotation error, degrees (≤ 0.1).
    pub base_t_cam_deg: f64,
    /// Largest distance of the reconstruction area's true corners from the fitted table
    /// plane, millimetres (≤ 0.2).
    pub table_plane_max_mm: f64,
    /// Largest error of a reconstruction-area corner through the calibrated table frame
    /// (`base_T_table`), millimetres.
    pub table_frame_max_mm: f64,
}

/// What calibration knows of a cell beforehand, from its drawings: the mat's and the
/// target's boards, the projector's frame, how the target is mounted on the tool, and where
/// the robot's base stands on the table (to aim the views). A real cell configures these;
/// `folio-workcell` serves its own (`DESIGN`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellDesign {
    /// The ChArUco mat whose frame is the table frame.
    pub frame_board: BoardSpec,
    /// The target the robot carries.
    pub target_board: BoardSpec,
    /// The projector's frame, pixels.
    pub projector_size: [u32; 2],
    /// The target on the tool, nominal.
    pub tool_t_target: Rigid3,
    /// The table in the robot's base frame, nominal.
    pub base_t_table: Rigid3,
    /// The areas the work is done in, and the paper.
    pub site: TableSite,
}

impl CellDesign {
    /// The design of `layout`'s cell.
    pub fn of(layout: &CellLayout) -> Self {
        Self {
            frame_board: layout.frame_board.clone(),
            target_board: layout.target_board.clone(),
            projector_size: layout.projector_size,
            tool_t_target: layout.tool_t_target,
            base_t_table: layout.base_t_table,
            site: TableSite {
                detection_area: layout.detection_area,
                reconstruction_area: layout.reconstruction_area,
                page_long_side_m: layout.page_long_side_m,
                paper_thickness_m: layout.paper_thickness_m,
            },
        }
    }
}

/// What a person at the table does while the cell calibrates: mount the target on the tool
/// and take it off, dim the lamps and bring them back.
pub trait CellPerson {
    /// Mounts (true) or takes off (false) the target.
    fn mount_target(&mut self, mounted: bool) -> Result<(), WorkcellError>;
    /// Sets the room's lamps to `share` of the working light.
    fn set_room_light(&mut self, share: f64) -> Result<(), WorkcellError>;
}

impl CellPerson for &World {
    fn mount_target(&mut self, mounted: bool) -> Result<(), WorkcellError> {
        World::mount_target(self, mounted);
        Ok(())
    }

    fn set_room_light(&mut self, share: f64) -> Result<(), WorkcellError> {
        World::set_room_light(self, share);
        Ok(())
    }
}

/// A calibration, and how many target views it used.
#[derive(Debug, Clone)]
pub struct Calibrated {
    /// What the cell saves.
    pub file: CalibrationFile,
    /// Views of the target the intrinsics kept, of [`VIEWS`].
    pub views_used: usize,
}

/// Calibrates `world`'s cell in process and checks the result against its truth.
pub fn calibrate_cell(
    world: &World,
    camera: &mut dyn FrameSource,
    overlay: &mut OverlayClient,
    progress: &Progress,
    cancel: &CancelToken,
) -> Result<CalibrationRun, WorkcellError> {
    let mut person = world;
    let done = calibrate(
        &CellDesign::of(&world.layout),
        world.sim.addresses(),
        &mut person,
        camera,
        overlay,
        progress,
        cancel,
    )?;
    let check = check_against_truth(&world.layout, &done.file, done.views_used)?;
    Ok(CalibrationRun { file: done.file, check })
}

/// Calibrates the cell of `design` from the frames of `camera`: the robot at `robot` carries
/// the target, `person` mounts it and dims the lamps, and the pattern is shown through
/// `overlay` (the projector takes one console at a time, so the caller keeps the one
/// connection). One progress step per view and per part; a cancel is honoured between views.
/// A camera, robot or person that fails stops the calibration with its error; nothing is
/// written, and the cell can be calibrated again.
pub fn calibrate(
    design: &CellDesign,
    robot_at: CellAddresses,
    person: &mut dyn CellPerson,
    camera: &mut dyn FrameSource,
    overlay: &mut OverlayClient,
    progress: &Progress,
    cancel: &CancelToken,
) -> Result<Calibrated, WorkcellError> {
    show(overlay, Scene::default())?;

    let mut arm = Arm::connect(robot_at, CONNECT_TIMEOUT).map_err(robot)?;
    let limits = MotionLimits::default();
    person.mount_target(true)?;
    let mut views = Vec::with_capacity(VIEWS);
    let mut poses = Vec::with_capacity(VIEWS);
    progress.set_total(VIEWS as u64 + 3, "showing the target to the camera");
    let start = arm.last_sample().map_or_else(Vector3::zeros, |sample| {
        Vector3::new(sample.tcp[0], sample.tcp[1], sample.tcp[2])
    });
    for (k, base_t_tool) in swept_from(target_views(design), start).iter().enumerate() {
        if cancel.is_cancelled() {
            person.mount_target(false)?;
            return Err(WorkcellError::Invalid("calibration cancelled".into()));
        }
        let waypoint = Waypoint {
            pose: UrPose::from_rigid(base_t_tool),
            speed: VIEW_SPEED,
            acceleration: VIEW_ACCELERATION,
        };
        let path = CheckedPath::new(vec![waypoint], &limits).map_err(robot)?;
        let reached = arm.move_through("calibration view", &path).map_err(robot)?;
        poses.push(UrPose(reached.tcp).to_rigid());
        views.push(to_gray(&next_frame(camera)?)?);
        progress.step(&format!("view {}", k + 1));
    }
    person.mount_target(false)?;
    let names: Vec<String> = (1..=views.len()).map(|k| format!("view-{k:02}")).collect();
    let by_name: HashMap<&str, &Mat> = names.iter().map(String::as_str).zip(&views).collect();
    let load = |name: &str| {
        by_name
            .get(name)
            .map(|image| (*image).clone())
            .ok_or_else(|| folio_calib::CalibError::Invalid(format!("no view called {name}")))
    };
    let silent = Progress::silent();
    let camera_part = calibrate_camera(&design.target_board, "workcell target", &names, load, &silent, cancel)?;
    let intrinsics = camera_part.calibration.intrinsics;
    let views_used = views.len() - camera_part.calibration.rejected.len();
    progress.step(&format!("intrinsics: RMS {:.3} px", camera_part.calibration.rms_px));

    let samples = assemble_samples(&design.target_board, &intrinsics, &poses, &names, load, &silent, cancel)?;
    let robot_part = solve_robot(
        &samples.samples,
        &HandEyeParams::default(),
        provenance_of(names.clone()),
    )?;
    progress.step(&format!(
        "hand-eye: {:.3} mm, {:.4} deg RMS",
        robot_part.calibration.rms_translation_mm, robot_part.calibration.rms_rotation_deg
    ));

    let mat_view = to_gray(&next_frame(camera)?)?;
    let table = fit_table_to_board(
        &mat_view,
        &design.frame_board,
        &intrinsics,
        provenance_of(vec!["mat view".into()]),
    )?;

    let pattern = ProjectorPattern::new(design.projector_size[0], design.projector_size[1])?;
    show(overlay, pattern.scene(&pattern.render()?)?)?;
    person.set_room_light(DIMMED)?;
    let pattern_frame = next_frame(camera);
    person.set_room_light(WORKING_LIGHT)?;
    let pattern_view = to_gray(&pattern_frame?)?;
    show(overlay, Scene::default())?;
    let raw = detect_pattern_pairs(&pattern_view, &pattern)?;
    let pairs = undistorted_pairs(&raw, &intrinsics)?;
    let estimate = solve_projector(&pairs, &HomographyParams::default())?;
    let projector_part = projector_part(
        &estimate,
        design.projector_size,
        CameraPixels::Undistorted,
        provenance_of(vec!["pattern view".into()]),
    )?;
    progress.step(&format!("projector: {:.3} px RMS", estimate.rms_px));

    let file = CalibrationFile {
        camera: Some(camera_part.calibration),
        table: Some(table.calibration),
        projector: Some(projector_part),
        robot: Some(robot_part.calibration),
        ..CalibrationFile::default()
    };
    Ok(Calibrated { file, views_used })
}

/// The camera's next frame; a source with no more frames is an error.
pub fn next_frame(camera: &mut dyn FrameSource) -> Result<Mat, WorkcellError> {
    camera.grab()?.ok_or_else(|| {
        WorkcellError::Vision(folio_vision::VisionError::FrameSource {
            source_name: camera.describe(),
            problem: "gave no more frames".into(),
        })
    })
}

/// Sends `scene` and waits until the projector has drawn it.
fn show(overlay: &mut OverlayClient, scene: Scene) -> Result<(), WorkcellError> {
    match overlay.send(&Message::Scene(scene)) {
        Ok(Reply::Ok) => Ok(()),
        Ok(other) => Err(WorkcellError::Projector(format!("the projector answered {other:?}"))),
        Err(error) => Err(WorkcellError::Projector(error.to_string())),
    }
}

fn robot(error: impl std::fmt::Display) -> WorkcellError {
    WorkcellError::Robot(error.to_string())
}

/// The tool poses (`base_T_tool`) that show the target to the camera, on three arcs in front
/// of the robot's base (0.22, 0.30 and 0.38 m from its axis, swept from one side of the table
/// to the other), 0.10 to 0.24 m above the table (the far arc lower, within the arm's
/// reach), tilted up to 35° and turned up to 40°, so that the views cover the image and vary
/// in depth and angle.
pub fn target_views(design: &CellDesign) -> Vec<Rigid3> {
    let spec = &design.target_board;
    let centre_in_target = Vector3::new(
        f64::from(spec.squares_x) * spec.square_length_m / 2.0,
        f64::from(spec.squares_y) * spec.square_length_m / 2.0,
        0.0,
    );
    let base_in_table = design.base_t_table.inverse().translation();
    let target_t_tool = design.tool_t_target.inverse();
    (0..VIEWS)
        .map(|k| {
            let turn = std::f64::consts::TAU * k as f64 / VIEWS as f64;
            let sweep = (20.0 + 140.0 * k as f64 / (VIEWS - 1) as f64).to_radians();
            let radius = [0.22, 0.30, 0.38][k % 3];
            let highest = if k % 3 == 2 { 0.16 } else { 0.24 };
            let height = 0.10 + (highest - 0.10) * ((k * 7) % VIEWS) as f64 / VIEWS as f64;
            let tilt = 35f64.to_radians();
            let rotation = Rotation3::from_euler_angles(
                tilt * (turn * 3.0).sin(),
                tilt * (turn * 2.0 + 1.0).cos(),
                40f64.to_radians() * (turn * 5.0).sin(),
            );
            let centre = Vector3::new(
                base_in_table.x + radius * sweep.cos(),
                base_in_table.y - radius * sweep.sin(),
                -height,
            );
            let table_t_target = Rigid3::from_parts(rotation, centre - rotation * centre_in_target);
            design
                .base_t_table
                .then_after(&table_t_target)
                .then_after(&target_t_tool)
        })
        .collect()
}

/// `views` (swept round the front of the base) from the end nearer in azimuth to `start`, so
/// that no straight move between two of them passes over the base, where the arm cannot
/// reach.
fn swept_from(mut views: Vec<Rigid3>, start: Vector3<f64>) -> Vec<Rigid3> {
    let gap = |view: Option<&Rigid3>| {
        view.map_or(f64::INFINITY, |view| {
            let p = view.translation();
            let d = p.y.atan2(p.x) - start.y.atan2(start.x);
            d.sin().atan2(d.cos()).abs()
        })
    };
    if gap(views.last()) < gap(views.first()) {
        views.reverse();
    }
    views
}

/// The errors of `file` against `layout`'s truth.
pub fn check_against_truth(
    layout: &CellLayout,
    file: &CalibrationFile,
    views_used: usize,
) -> Result<CalibrationCheck, WorkcellError> {
    let missing = |part: &str| WorkcellError::Invalid(format!("the calibration has no {part} part"));
    let camera = file.camera.as_ref().ok_or_else(|| missing("camera"))?;
    let robot = file.robot.as_ref().ok_or_else(|| missing("robot"))?;
    let table = file.table.as_ref().ok_or_else(|| missing("table"))?;
    let truth = &layout.camera;
    let found = &camera.intrinsics;
    let focal_error_pct = 100.0 * ((found.fx - truth.fx).abs() / truth.fx).max((found.fy - truth.fy).abs() / truth.fy);

    let [pw, ph] = layout.projector_size.map(f64::from);
    let mut errors = Vec::new();
    for row in 0..=12 {
        for column in 0..=20 {
            let p = Point2::new(
                (pw - 1.0) * f64::from(column) / 20.0,
                (ph - 1.0) * f64::from(row) / 12.0,
            );
            let Some(seen) = layout.true_pixel_of_table(transfer(&layout.table_h_projector, &p)) else {
                continue;
            };
            let inside =
                (0.0..f64::from(truth.width)).contains(&seen.x) && (0.0..f64::from(truth.height)).contains(&seen.y);
            if !inside {
                continue;
            }
            let mapped = file
                .projector_pixel(seen)
                .map_err(|e| WorkcellError::Invalid(e.to_string()))?;
            errors.push((mapped - p).norm());
        }
    }
    let projector_max_px = errors.iter().copied().fold(0.0, f64::max);
    let projector_rms_px = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len().max(1) as f64).sqrt();

    let base_t_cam_true = layout.base_t_table.then_after(&layout.cam_t_table.inverse());
    let difference = base_t_cam_true.inverse().then_after(&robot.base_t_cam);
    let base_t_cam_mm = (robot.base_t_cam.translation() - base_t_cam_true.translation()).norm() * 1e3;
    let base_t_cam_deg = rotation_vector(&difference.rotation()).norm().to_degrees();

    let base_t_table = file.base_t_table().map_err(|e| WorkcellError::Invalid(e.to_string()))?;
    let mut table_plane_max_mm: f64 = 0.0;
    let mut table_frame_max_mm: f64 = 0.0;
    for corner in layout.reconstruction_area.corners() {
        let on_table = Point3::new(corner.x, corner.y, 0.0);
        let in_camera = layout.cam_t_table.apply(&on_table);
        table_plane_max_mm = table_plane_max_mm.max(table.cam_plane.signed_distance(&in_camera).abs() * 1e3);
        let true_in_base = layout.base_t_table.apply(&on_table);
        table_frame_max_mm = table_frame_max_mm.max((base_t_table.apply(&on_table) - true_in_base).norm() * 1e3);
    }
    Ok(CalibrationCheck {
        views_used,
        reprojection_rms_px: camera.rms_px,
        focal_error_pct,
        projector_max_px,
        projector_rms_px,
        base_t_cam_mm,
        base_t_cam_deg,
        table_plane_max_mm,
        table_frame_max_mm,
    })
}
