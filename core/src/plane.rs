//! The table plane in the camera frame, and the pixel → 3D point step of the robot path: the
//! ray through a pixel meets the plane.

use crate::camera::{CameraError, CameraIntrinsics};
use nalgebra::{Point2, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Rays more grazing than this (cosine of the angle between ray and plane normal) are
/// refused: the intersection would be too far away and too sensitive to be of use.
const MIN_RAY_PLANE_COSINE: f64 = 1e-6;

/// A plane `{p : normal · p = offset}` with a unit normal, in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "PlaneRecord", into = "PlaneRecord")]
pub struct Plane {
    normal: Vector3<f64>,
    offset: f64,
}

/// The stored form of a [`Plane`].
#[derive(Serialize, Deserialize)]
struct PlaneRecord {
    normal: [f64; 3],
    offset_m: f64,
}

/// Why a plane cannot be built, or a ray does not meet it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlaneError {
    /// The normal is zero or a value is not finite.
    #[error("plane: {0}")]
    Invalid(String),
    /// The ray runs parallel to the plane or meets it behind the camera.
    #[error("the ray through pixel ({x:.1}, {y:.1}) does not meet the table plane in front of the camera")]
    Missed {
        /// Pixel x.
        x: f64,
        /// Pixel y.
        y: f64,
    },
    /// The pixel cannot be turned into a ray.
    #[error(transparent)]
    Camera(#[from] CameraError),
}

impl Plane {
    /// The plane through `point` with normal `normal` (normalised here).
    pub fn new(normal: Vector3<f64>, point: &Point3<f64>) -> Result<Self, PlaneError> {
        let length = normal.norm();
        if !length.is_finite() || length < 1e-12 || point.iter().any(|v| !v.is_finite()) {
            return Err(PlaneError::Invalid(format!(
                "normal {normal:?} through {point:?} is not a plane"
            )));
        }
        let normal = normal / length;
        Ok(Self {
            normal,
            offset: normal.dot(&point.coords),
        })
    }

    /// The unit normal.
    pub fn normal(&self) -> Vector3<f64> {
        self.normal
    }

    /// `d` in `n · p = d`: the signed distance of the origin's projection along the normal.
    pub fn offset(&self) -> f64 {
        self.offset
    }

    /// Signed distance of a point from the plane, along the normal.
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) - self.offset
    }

    /// Where the ray `origin + t·direction`, `t > 0`, meets the plane.
    pub fn intersect_ray(&self, origin: &Point3<f64>, direction: &Vector3<f64>) -> Option<Point3<f64>> {
        let along = self.normal.dot(direction);
        if along.abs() < MIN_RAY_PLANE_COSINE * direction.norm() {
            return None;
        }
        let t = (self.offset - self.normal.dot(&origin.coords)) / along;
        (t > 0.0 && t.is_finite()).then(|| origin + direction * t)
    }

    /// The 3D point, in the camera frame, that a camera pixel sees on this plane (the plane is
    /// in the camera frame too): undistort, cast the ray, intersect.
    pub fn point_at_pixel(&self, camera: &CameraIntrinsics, pixel: Point2<f64>) -> Result<Point3<f64>, PlaneError> {
        let direction = camera.ray_through_pixel(pixel)?;
        self.intersect_ray(&Point3::origin(), &direction)
            .ok_or(PlaneError::Missed { x: pixel.x, y: pixel.y })
    }
}

impl TryFrom<PlaneRecord> for Plane {
    type Error = PlaneError;

    fn try_from(record: PlaneRecord) -> Result<Self, PlaneError> {
        let normal = Vector3::from(record.normal);
        if !record.offset_m.is_finite() || (normal.norm() - 1.0).abs() > 1e-6 {
            return Err(PlaneError::Invalid(format!(
                "normal {:?} must be a unit vector and offset {} finite",
                record.normal, record.offset_m
            )));
        }
        Ok(Self {
            normal,
            offset: record.offset_m,
        })
    }
}

impl From<Plane> for PlaneRecord {
    fn from(plane: Plane) -> Self {
        Self {
            normal: plane.normal.into(),
            offset_m: plane.offset,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Rigid3;

    /// A camera 1 m above a tilted table: every pixel's 3D point, found by undistorting and
    /// intersecting, must be the true point within 0.2 mm (the issue's bound) — in fact far
    /// better, since nothing here is noisy.
    #[test]
    fn pixel_to_table_point_is_exact_at_one_metre() {
        let camera = CameraIntrinsics {
            distortion: [-0.21, 0.05, 0.0006, -0.0004, 0.002],
            ..CameraIntrinsics::pinhole(1920, 1080, 1450.0, 1448.0, 955.0, 545.0)
        };
        let cam_t_table = Rigid3::from_rotation_vector(Vector3::new(0.12, -0.08, 0.4), Vector3::new(0.03, -0.02, 1.0));
        let plane = Plane::new(
            cam_t_table.rotation() * Vector3::z(),
            &Point3::from(cam_t_table.translation()),
        )
        .unwrap();
        let mut worst: f64 = 0.0;
        for i in 0..15 {
            for j in 0..15 {
                let on_table = Point3::new(-0.3 + 0.04 * f64::from(i), -0.2 + 0.028 * f64::from(j), 0.0);
                let in_camera = cam_t_table.apply(&on_table);
                let Some(pixel) = camera.project(&in_camera.coords) else {
                    continue;
                };
                if pixel.x < 0.0 || pixel.y < 0.0 || pixel.x > 1919.0 || pixel.y > 1079.0 {
                    continue;
                }
                let found = plane.point_at_pixel(&camera, pixel).unwrap();
                worst = worst.max((found - in_camera).norm());
            }
        }
        assert!(worst < 0.2e-3, "worst 3D error {:.4} mm", worst * 1e3);
        assert!(worst < 1e-6, "noise-free data should be exact, got {:.2e} m", worst);
    }

    #[test]
    fn rays_parallel_to_or_away_from_the_plane_miss() {
        let plane = Plane::new(Vector3::z(), &Point3::new(0.0, 0.0, 1.0)).unwrap();
        assert!(plane.intersect_ray(&Point3::origin(), &Vector3::x()).is_none());
        assert!(plane.intersect_ray(&Point3::origin(), &-Vector3::z()).is_none());
        assert!(Plane::new(Vector3::zeros(), &Point3::origin()).is_err());
    }

    #[test]
    fn stored_planes_must_have_unit_normals() {
        let bad = r#"{"normal": [0.0, 0.0, 2.0], "offset_m": 1.0}"#;
        assert!(serde_json::from_str::<Plane>(bad).is_err());
        let good = r#"{"normal": [0.0, 0.0, 1.0], "offset_m": 1.0}"#;
        assert_eq!(serde_json::from_str::<Plane>(good).unwrap().offset(), 1.0);
    }
}
