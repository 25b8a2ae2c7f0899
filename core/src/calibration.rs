//! The workcell's calibration file: camera intrinsics, the camera → projector homography, the
//! camera-robot hand-eye result and the table plane, each with its residuals and where it came
//! from. JSON, versioned, and checked on load so that a damaged or hand-edited file is refused
//! with the file's name and the problem rather than moving a robot to a wrong place.

use crate::bounded_read::{read_at_most, BoundedReadError};
use crate::camera::CameraIntrinsics;
use crate::plane::{Plane, PlaneError};
use crate::pose::homography_defect;
use crate::rigid::Rigid3;
use nalgebra::{Point2, Point3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The format version this build writes and reads.
/// Largest calibration file read, bytes: a real one is a few kilobytes.
pub const MAX_CALIBRATION_FILE_BYTES: u64 = 1 << 20;

pub const CALIBRATION_FORMAT_VERSION: u32 = 1;

/// A table plane farther from the camera than this (metres) is taken for a unit mistake.
const MAX_TABLE_DISTANCE_M: f64 = 10.0;

/// Where a calibration result came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// When it was computed, RFC 3339 (UTC).
    pub created: String,
    /// The program and version that computed it.
    pub tool: String,
    /// The input files it was computed from.
    pub inputs: Vec<String>,
}

/// Camera intrinsics from ChArUco images.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraCalibration {
    /// The intrinsics.
    pub intrinsics: CameraIntrinsics,
    /// RMS reprojection error over the images kept, in pixels.
    pub rms_px: f64,
    /// Each kept image and its own RMS reprojection error.
    pub per_image_rms_px: Vec<(String, f64)>,
    /// Images left out, and why.
    pub rejected: Vec<(String, String)>,
    /// Where it came from.
    pub provenance: Provenance,
}

/// The homography from camera pixels to projector pixels (`T^C_P` of DESIGN.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProjectorCalibration {
    /// 3×3 row-major, `projector_px ~ H · camera_px`.
    pub projector_h_camera: [[f64; 3]; 3],
    /// Which camera pixels the homography takes (files without the key: raw ones).
    #[serde(default)]
    pub camera_pixels: CameraPixels,
    /// Projector resolution the pattern was drawn at.
    pub projector_size: [u32; 2],
    /// RMS transfer error of the inlier correspondences, in projector pixels.
    pub rms_px: f64,
    /// Correspondences used, and how many of them were inliers.
    pub correspondences: usize,
    /// Inlier count.
    pub inliers: usize,
    /// Where it came from.
    pub provenance: Provenance,
}

/// The camera pixels a projector homography takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraPixels {
    /// As the camera gives them: exact only for a lens without distortion.
    #[default]
    Raw,
    /// Undistorted with the camera part's intrinsics (pinhole pixels `K · ray`), which a
    /// homography maps exactly to the projector for a flat table.
    Undistorted,
}

/// The eye-to-hand result (`T^C_R` of DESIGN.md): where the camera is in the robot base frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandEyeCalibration {
    /// The camera in the robot base frame, `base_T_cam` in the file (files written before the
    /// names followed the contract have `base_t_cam`, which is still read).
    #[serde(rename = "base_T_cam", alias = "base_t_cam")]
    pub base_t_cam: Rigid3,
    /// The calibration board on the tool, `tool_T_target` (formerly `tool_t_target`).
    #[serde(rename = "tool_T_target", alias = "tool_t_target")]
    pub tool_t_target: Rigid3,
    /// RMS rotation residual of the kept samples, degrees.
    pub rms_rotation_deg: f64,
    /// RMS translation residual of the kept samples, millimetres.
    pub rms_translation_mm: f64,
    /// Indices (0-based, in input order) of the samples dropped as outliers.
    pub rejected_samples: Vec<usize>,
    /// Samples in the input.
    pub samples: usize,
    /// Where it came from.
    pub provenance: Provenance,
}

/// The table's plane in the camera frame, and the table frame on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableCalibration {
    /// The plane, in the camera frame.
    pub cam_plane: Plane,
    /// The table frame (`table`: its z = 0 plane is the table's, its x and y the board's edges
    /// when fitted from a board image) in the camera frame; `None` when the plane was fitted
    /// from bare points, which fix no axes.
    #[serde(rename = "cam_T_table", default, skip_serializing_if = "Option::is_none")]
    pub cam_t_table: Option<Rigid3>,
    /// RMS distance of the fitted points from the plane, millimetres.
    pub rms_mm: f64,
    /// Points the plane was fitted to.
    pub points: usize,
    /// Where it came from.
    pub provenance: Provenance,
}

/// Everything the cell knows about its geometry. Each part is present once calibrated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationFile {
    /// Format version; see [`CALIBRATION_FORMAT_VERSION`].
    pub version: u32,
    /// Camera intrinsics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraCalibration>,
    /// Camera → projector homography.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projector: Option<ProjectorCalibration>,
    /// Camera → robot base.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<HandEyeCalibration>,
    /// The table plane.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<TableCalibration>,
}

/// Why a calibration file cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationFileError {
    /// The file cannot be read or written.
    #[error("calibration file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not valid JSON of this format (a rotation that is not orthonormal lands
    /// here too, with the field's position).
    #[error("calibration file {path}: {source}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// The file parses but a value is not usable.
    #[error("calibration file {path}: {problem}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
}

/// Why a camera pixel cannot be turned into a point for the robot.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PixelLookupError {
    /// The calibration file lacks a part the lookup needs.
    #[error("the calibration has no {0} part yet: run `folio-calib {1}` first")]
    Missing(&'static str, &'static str),
    /// The pixel's ray does not meet the table.
    #[error(transparent)]
    Plane(#[from] PlaneError),
    /// The pixel cannot be undistorted.
    #[error(transparent)]
    Camera(crate::camera::CameraError),
}

impl Default for CalibrationFile {
    fn default() -> Self {
        Self {
            version: CALIBRATION_FORMAT_VERSION,
            camera: None,
            projector: None,
            robot: None,
            table: None,
        }
    }
}

impl CalibrationFile {
    /// Reads and validates a calibration file (at most [`MAX_CALIBRATION_FILE_BYTES`]).
    pub fn load(path: &Path) -> Result<Self, CalibrationFileError> {
        let contents = read_at_most(path, MAX_CALIBRATION_FILE_BYTES).map_err(|error| match error {
            BoundedReadError::Io(source) => CalibrationFileError::Io {
                path: path.to_owned(),
                source,
            },
            too_large @ BoundedReadError::TooLarge { .. } => CalibrationFileError::Invalid {
                path: path.to_owned(),
                problem: too_large.to_string(),
            },
        })?;
        let file: Self = serde_json::from_slice(&contents).map_err(|source| CalibrationFileError::Parse {
            path: path.to_owned(),
            source,
        })?;
        file.validate().map_err(|problem| CalibrationFileError::Invalid {
            path: path.to_owned(),
            problem,
        })?;
        Ok(file)
    }

    /// Reads the file if it exists, or starts an empty one: how each calibration step adds its
    /// part without losing the others.
    pub fn load_or_new(path: &Path) -> Result<Self, CalibrationFileError> {
        if path.exists() {
            Self::load(path)
        } else {
            Ok(Self::default())
        }
    }

    /// Validates, then writes the file atomically (a temporary file renamed over it), so that
    /// an interrupted write never leaves half a calibration behind.
    pub fn save(&self, path: &Path) -> Result<(), CalibrationFileError> {
        self.validate().map_err(|problem| CalibrationFileError::Invalid {
            path: path.to_owned(),
            problem,
        })?;
        let io_error = |source| CalibrationFileError::Io {
            path: path.to_owned(),
            source,
        };
        let text = serde_json::to_string_pretty(self).map_err(|source| CalibrationFileError::Parse {
            path: path.to_owned(),
            source,
        })?;
        let temporary = path.with_extension("json.partial");
        std::fs::write(&temporary, text + "\n").map_err(io_error)?;
        std::fs::rename(&temporary, path).map_err(io_error)
    }

    /// The point on the table, in the camera frame, that a camera pixel sees: undistort with the
    /// intrinsics, intersect the ray with the table plane.
    pub fn table_point_in_camera(&self, pixel: Point2<f64>) -> Result<Point3<f64>, PixelLookupError> {
        let camera = self
            .camera
            .as_ref()
            .ok_or(PixelLookupError::Missing("camera", "intrinsics"))?;
        let table = self
            .table
            .as_ref()
            .ok_or(PixelLookupError::Missing("table", "plane fit"))?;
        Ok(table.cam_plane.point_at_pixel(&camera.intrinsics, pixel)?)
    }

    /// The projector pixel that lights what camera pixel `pixel` sees (through the camera
    /// part's intrinsics first when the homography takes undistorted pixels).
    pub fn projector_pixel(&self, pixel: Point2<f64>) -> Result<Point2<f64>, PixelLookupError> {
        let projector = self
            .projector
            .as_ref()
            .ok_or(PixelLookupError::Missing("projector", "homography"))?;
        let camera_pixel = match projector.camera_pixels {
            CameraPixels::Raw => pixel,
            CameraPixels::Undistorted => {
                let camera = self
                    .camera
                    .as_ref()
                    .ok_or(PixelLookupError::Missing("camera", "intrinsics"))?;
                camera
                    .intrinsics
                    .pinhole_pixel(pixel)
                    .map_err(PixelLookupError::Camera)?
            }
        };
        let h = nalgebra::Matrix3::from_fn(|r, c| projector.projector_h_camera[r][c]);
        let p = h * nalgebra::Vector3::new(camera_pixel.x, camera_pixel.y, 1.0);
        Ok(Point2::new(p.x / p.z, p.y / p.z))
    }

    /// The robot path's lookup: the point on the table, in the robot base frame, that a camera
    /// pixel sees (ray ∩ table plane, then `base_T_cam`).
    pub fn table_point_in_base(&self, pixel: Point2<f64>) -> Result<Point3<f64>, PixelLookupError> {
        let robot = self
            .robot
            .as_ref()
            .ok_or(PixelLookupError::Missing("robot", "handeye"))?;
        Ok(robot.base_t_cam.apply(&self.table_point_in_camera(pixel)?))
    }

    /// The table frame in the robot base frame, `base_T_table = base_T_cam · cam_T_table`: how
    /// reconstruction-area targets (table frame) reach the robot.
    pub fn base_t_table(&self) -> Result<Rigid3, PixelLookupError> {
        let robot = self
            .robot
            .as_ref()
            .ok_or(PixelLookupError::Missing("robot", "handeye"))?;
        let cam_t_table = self
            .table
            .as_ref()
            .and_then(|table| table.cam_t_table)
            .ok_or(PixelLookupError::Missing("table frame", "plane fit --image"))?;
        Ok(robot.base_t_cam.then_after(&cam_t_table))
    }

    /// Checks every part for values a real cell cannot have.
    pub fn validate(&self) -> Result<(), String> {
        if self.version != CALIBRATION_FORMAT_VERSION {
            return Err(format!(
                "format version {} is not supported (this build reads version {CALIBRATION_FORMAT_VERSION})",
                self.version
            ));
        }
        if let Some(camera) = &self.camera {
            camera.intrinsics.validate().map_err(|e| e.to_string())?;
            check_residual("camera.rms_px", camera.rms_px)?;
        }
        if let Some(projector) = &self.projector {
            check_homography(&projector.projector_h_camera)?;
            check_residual("projector.rms_px", projector.rms_px)?;
            if projector.inliers > projector.correspondences {
                return Err("projector: more inliers than correspondences".into());
            }
            if projector.projector_size.contains(&0) {
                return Err(format!(
                    "projector: a projector of {}x{} px draws nothing",
                    projector.projector_size[0], projector.projector_size[1]
                ));
            }
        }
        if let Some(robot) = &self.robot {
            check_residual("robot.rms_rotation_deg", robot.rms_rotation_deg)?;
            check_residual("robot.rms_translation_mm", robot.rms_translation_mm)?;
            let distance = robot.base_t_cam.translation().norm();
            if distance > MAX_TABLE_DISTANCE_M {
                return Err(format!(
                    "robot.base_t_cam puts the camera {distance:.1} m from the base: metres expected"
                ));
            }
        }
        if let Some(table) = &self.table {
            check_residual("table.rms_mm", table.rms_mm)?;
            let distance = table.cam_plane.offset().abs();
            if !(0.0 < distance && distance < MAX_TABLE_DISTANCE_M) {
                return Err(format!(
                    "table plane is {distance:.3} m from the camera: it must be in front of it and under {MAX_TABLE_DISTANCE_M} m"
                ));
            }
            if let Some(cam_t_table) = &table.cam_t_table {
                check_table_frame(&table.cam_plane, cam_t_table)?;
            }
        }
        Ok(())
    }
}

fn check_residual(name: &str, value: f64) -> Result<(), String> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(format!("{name} is {value}: a residual must be finite and non-negative"))
    }
}

/// The table frame must lie on the plane (its origin within 1 mm, its z axis within 1° of the
/// plane's normal, either way round), or the two parts describe different tables.
fn check_table_frame(plane: &Plane, cam_t_table: &Rigid3) -> Result<(), String> {
    let origin = Point3::from(cam_t_table.translation());
    let off_mm = plane.signed_distance(&origin).abs() * 1e3;
    let z = cam_t_table.rotation() * nalgebra::Vector3::z();
    let tilt_deg = z.dot(&plane.normal()).abs().min(1.0).acos().to_degrees();
    if off_mm > 1.0 || tilt_deg > 1.0 {
        return Err(format!(
            "table.cam_T_table is not on the table plane (origin {off_mm:.2} mm off it, z axis {tilt_deg:.2}° from its normal)"
        ));
    }
    Ok(())
}

fn check_homography(rows: &[[f64; 3]; 3]) -> Result<(), String> {
    match homography_defect(rows) {
        Some(defect) => Err(format!("projector homography {defect}")),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Vector3};

    fn provenance() -> Provenance {
        Provenance {
            created: "2026-12-14T00:00:00Z".into(),
            tool: "test".into(),
            inputs: vec!["samples.json".into()],
        }
    }

    fn full_file() -> CalibrationFile {
        CalibrationFile {
            camera: Some(CameraCalibration {
                intrinsics: CameraIntrinsics::pinhole(1280, 720, 900.0, 900.0, 640.0, 360.0),
                rms_px: 0.2,
                per_image_rms_px: vec![("a.png".into(), 0.2)],
                rejected: vec![],
                provenance: provenance(),
            }),
            projector: Some(ProjectorCalibration {
                projector_h_camera: [[1.1, 0.01, 3.0], [0.0, 1.05, -2.0], [0.0, 0.0, 1.0]],
                camera_pixels: CameraPixels::Raw,
                projector_size: [1920, 1080],
                rms_px: 0.4,
                correspondences: 40,
                inliers: 38,
                provenance: provenance(),
            }),
            robot: Some(HandEyeCalibration {
                base_t_cam: Rigid3::from_rotation_vector(Vector3::new(3.0, 0.1, 0.0), Vector3::new(0.3, 0.0, 0.9)),
                tool_t_target: Rigid3::identity(),
                rms_rotation_deg: 0.1,
                rms_translation_mm: 0.6,
                rejected_samples: vec![4],
                samples: 30,
                provenance: provenance(),
            }),
            table: Some(TableCalibration {
                cam_plane: Plane::new(Vector3::new(0.0, 0.1, -1.0), &Point3::new(0.0, 0.0, 0.8)).unwrap(),
                cam_t_table: None,
                rms_mm: 0.1,
                points: 48,
                provenance: provenance(),
            }),
            ..CalibrationFile::default()
        }
    }

    #[test]
    fn round_trips_through_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("calibration.json");
        let file = full_file();
        file.save(&path).unwrap();
        assert_eq!(CalibrationFile::load(&path).unwrap(), file);
        assert!(!path.with_extension("json.partial").exists());
    }

    #[test]
    fn refuses_damaged_files_naming_the_file_and_the_problem() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("calibration.json");
        full_file().save(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();

        let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
        json["robot"]["base_T_cam"][0][0] = serde_json::json!(2.0);
        std::fs::write(&path, json.to_string()).unwrap();
        let err = CalibrationFile::load(&path).unwrap_err().to_string();
        assert!(err.contains("calibration.json") && err.contains("orthonormal"), "{err}");

        let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
        json["version"] = serde_json::json!(7);
        std::fs::write(&path, json.to_string()).unwrap();
        let err = CalibrationFile::load(&path).unwrap_err().to_string();
        assert!(err.contains("version 7"), "{err}");

        let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
        json["projector"]["projector_h_camera"] = serde_json::json!([[1, 2, 3], [2, 4, 6], [0, 0, 1]]);
        std::fs::write(&path, json.to_string()).unwrap();
        let err = CalibrationFile::load(&path).unwrap_err().to_string();
        assert!(err.contains("singular"), "{err}");

        std::fs::write(&path, &text[..text.len() / 2]).unwrap();
        let err = CalibrationFile::load(&path).unwrap_err().to_string();
        assert!(err.contains("calibration.json"), "{err}");
    }

    /// Every number of `value`, as a JSON pointer.
    fn number_pointers(value: &serde_json::Value, at: String, out: &mut Vec<String>) {
        match value {
            serde_json::Value::Number(_) => out.push(at),
            serde_json::Value::Array(items) => {
                for (k, item) in items.iter().enumerate() {
                    number_pointers(item, format!("{at}/{k}"), out);
                }
            }
            serde_json::Value::Object(fields) => {
                for (key, field) in fields {
                    number_pointers(field, format!("{at}/{key}"), out);
                }
            }
            _ => {}
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
        /// A calibration file with any of its numbers replaced by anything, or cut anywhere, is
        /// either refused naming the file, or it is a file that validates, saves and reads back
        /// the same, with nothing left of a refused one in the file it was to replace.
        #[test]
        fn damaged_calibration_files_are_refused_or_valid(
            edits in proptest::collection::vec((proptest::prelude::any::<usize>(), proptest::prelude::any::<f64>(), 0u8..4), 1..4),
            cut in proptest::option::of(proptest::prelude::any::<usize>()),
        ) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("cell.json");
            let mut json = serde_json::to_value(full_file()).unwrap();
            let mut pointers = Vec::new();
            number_pointers(&json, String::new(), &mut pointers);
            for (which, number, kind) in edits {
                let replacement = match kind {
                    0 => serde_json::json!(number),
                    1 => serde_json::json!(number * 1e300),
                    2 => serde_json::json!(-number.abs()),
                    _ => serde_json::json!("a word"),
                };
                if let Some(slot) = json.pointer_mut(&pointers[which % pointers.len()]) {
                    *slot = replacement;
                }
            }
            let mut text = json.to_string();
            if let Some(cut) = cut {
                text.truncate(cut % (text.len() + 1));
            }
            std::fs::write(&path, &text).unwrap();
            match CalibrationFile::load(&path) {
                Err(error) => proptest::prop_assert!(error.to_string().contains("cell.json"), "{}", error),
                Ok(file) => {
                    proptest::prop_assert!(file.validate().is_ok());
                    let copy = dir.path().join("copy.json");
                    file.save(&copy).unwrap();
                    proptest::prop_assert_eq!(CalibrationFile::load(&copy).unwrap(), file);
                }
            }
        }
    }

    #[test]
    fn a_file_too_large_to_be_a_calibration_is_refused_unread() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("huge.json");
        let file = std::fs::File::create(&path).unwrap();
        file.set_len(MAX_CALIBRATION_FILE_BYTES + 1).unwrap();
        let err = CalibrationFile::load(&path).unwrap_err().to_string();
        assert!(err.contains("huge.json") && err.contains("at most"), "{err}");
    }

    /// Camera, table and robot parts together take a pixel to the robot base frame: the
    /// principal pixel of a camera looking straight down at a table 0.8 m away lands 0.8 m
    /// along the camera's axis, wherever `base_T_cam` puts that.
    #[test]
    fn a_pixel_reaches_the_robot_base_frame_through_every_part() {
        let mut file = full_file();
        let robot = file.robot.clone().unwrap();
        let principal = Point2::new(640.0, 360.0);
        file.table = Some(TableCalibration {
            cam_plane: Plane::new(Vector3::z(), &Point3::new(0.0, 0.0, 0.8)).unwrap(),
            ..file.table.clone().unwrap()
        });
        let in_base = file.table_point_in_base(principal).unwrap();
        let expected = robot.base_t_cam.apply(&Point3::new(0.0, 0.0, 0.8));
        assert!((in_base - expected).norm() < 1e-12);
        file.robot = None;
        let err = file.table_point_in_base(principal).unwrap_err().to_string();
        assert!(
            err.contains("no robot part") && err.contains("folio-calib handeye"),
            "{err}"
        );
    }
}
