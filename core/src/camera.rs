//! The pinhole camera with OpenCV's radial-tangential distortion (`k1 k2 p1 p2 k3`), and the
//! way back from a pixel to the ray it sees.
//!
//! The camera frame is the optical frame of DESIGN.md: x right, y down, z forward; pixels have
//! the centre of the top-left pixel at (0, 0), as in OpenCV.

use nalgebra::{Matrix2, Point2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Newton steps allowed when undoing the distortion of a pixel; two or three suffice for any
/// lens OpenCV can calibrate, the rest is a margin for strong barrel distortion at the corners.
const UNDISTORT_MAX_STEPS: usize = 30;

/// Undistortion stops when the distorted guess is this close to the pixel, in normalised
/// image units (about 1e-9 px for a 1000 px focal length).
const UNDISTORT_TOLERANCE: f64 = 1e-12;

/// A camera's intrinsics: focal lengths and principal point in pixels, distortion
/// coefficients in OpenCV's order, and the image size they were calibrated at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraIntrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, in pixels.
    pub fx: f64,
    /// Focal length along y, in pixels.
    pub fy: f64,
    /// Principal point x, in pixels.
    pub cx: f64,
    /// Principal point y, in pixels.
    pub cy: f64,
    /// `[k1, k2, p1, p2, k3]`.
    pub distortion: [f64; 5],
}

/// Why intrinsics are not usable, or a pixel cannot be turned into a ray.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// A value that must be finite and in range is not.
    #[error("camera intrinsics: {0}")]
    Invalid(String),
    /// Undistortion did not converge: the pixel is outside the region the distortion model
    /// describes.
    #[error("pixel ({x:.1}, {y:.1}) cannot be undistorted: it lies outside the region the distortion model covers")]
    NotUndistortable {
        /// Pixel x.
        x: f64,
        /// Pixel y.
        y: f64,
    },
}

impl CameraIntrinsics {
    /// A camera without distortion.
    pub fn pinhole(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            distortion: [0.0; 5],
        }
    }

    /// Checks that every value is finite and physically plausible.
    pub fn validate(&self) -> Result<(), CameraError> {
        let invalid = |what: String| Err(CameraError::Invalid(what));
        if self.width == 0 || self.height == 0 {
            return invalid(format!("image size {}x{} is empty", self.width, self.height));
        }
        let values = [self.fx, self.fy, self.cx, self.cy];
        if values.iter().chain(self.distortion.iter()).any(|v| !v.is_finite()) {
            return invalid("a value is not finite".into());
        }
        if self.fx <= 0.0 || self.fy <= 0.0 {
            return invalid(format!(
                "focal lengths must be positive (fx {}, fy {})",
                self.fx, self.fy
            ));
        }
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        if !(0.0..=w).contains(&self.cx) || !(0.0..=h).contains(&self.cy) {
            return invalid(format!(
                "principal point ({:.1}, {:.1}) is outside the {}x{} image",
                self.cx, self.cy, self.width, self.height
            ));
        }
        if self.distortion.iter().any(|k| k.abs() > 100.0) {
            return invalid(format!(
                "distortion coefficients {:?} are out of any sane range",
                self.distortion
            ));
        }
        Ok(())
    }

    /// Applies the distortion to a point of the normalised image plane (`x/z`, `y/z`).
    pub fn distort_normalised(&self, p: Vector2<f64>) -> Vector2<f64> {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        Vector2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// The Jacobian of [`Self::distort_normalised`] at `p`.
    fn distortion_jacobian(&self, p: Vector2<f64>) -> Matrix2<f64> {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let d_radial_d_r2 = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);
        // ∂r²/∂x = 2x, ∂r²/∂y = 2y.
        let dxx = radial + x * d_radial_d_r2 * 2.0 * x + 2.0 * p1 * y + p2 * 6.0 * x;
        let dxy = x * d_radial_d_r2 * 2.0 * y + 2.0 * p1 * x + p2 * 2.0 * y;
        let dyx = y * d_radial_d_r2 * 2.0 * x + p1 * 2.0 * x + 2.0 * p2 * y;
        let dyy = radial + y * d_radial_d_r2 * 2.0 * y + p1 * 6.0 * y + 2.0 * p2 * x;
        Matrix2::new(dxx, dxy, dyx, dyy)
    }

    /// Projects a point of the camera frame to a pixel; `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        if p.z <= 0.0 {
            return None;
        }
        let distorted = self.distort_normalised(Vector2::new(p.x / p.z, p.y / p.z));
        Some(Point2::new(
            self.fx * distorted.x + self.cx,
            self.fy * distorted.y + self.cy,
        ))
    }

    /// The point of the normalised image plane that the pixel sees, with the distortion undone
    /// by Newton's method.
    pub fn undistort_pixel(&self, pixel: Point2<f64>) -> Result<Vector2<f64>, CameraError> {
        let target = Vector2::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy);
        let mut guess = target;
        for _ in 0..UNDISTORT_MAX_STEPS {
            let error = self.distort_normalised(guess) - target;
            if error.norm() < UNDISTORT_TOLERANCE {
                return Ok(guess);
            }
            let step = self
                .distortion_jacobian(guess)
                .try_inverse()
                .ok_or(CameraError::NotUndistortable { x: pixel.x, y: pixel.y })?
                * error;
            guess -= step;
            if !guess.iter().all(|v| v.is_finite()) {
                break;
            }
        }
        Err(CameraError::NotUndistortable { x: pixel.x, y: pixel.y })
    }

    /// Where the pixel would be without the distortion: `K` applied to the undistorted point.
    pub fn pinhole_pixel(&self, pixel: Point2<f64>) -> Result<Point2<f64>, CameraError> {
        let normalised = self.undistort_pixel(pixel)?;
        Ok(Point2::new(
            self.fx * normalised.x + self.cx,
            self.fy * normalised.y + self.cy,
        ))
    }

    /// The unit direction, in the camera frame, of the ray through a pixel.
    pub fn ray_through_pixel(&self, pixel: Point2<f64>) -> Result<Vector3<f64>, CameraError> {
        let normalised = self.undistort_pixel(pixel)?;
        Ok(Vector3::new(normalised.x, normalised.y, 1.0).normalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lens() -> CameraIntrinsics {
        CameraIntrinsics {
            distortion: [-0.28, 0.09, 0.0008, -0.0005, -0.01],
            ..CameraIntrinsics::pinhole(1920, 1080, 1400.0, 1395.0, 962.5, 538.0)
        }
    }

    #[test]
    fn undistortion_inverts_projection_to_the_image_corners() {
        let camera = lens();
        for (x, y) in [(0.0, 0.0), (1919.0, 1079.0), (960.0, 540.0), (100.0, 900.0)] {
            let pixel = Point2::new(x, y);
            let ray = camera.ray_through_pixel(pixel).unwrap();
            let back = camera.project(&(ray * 2.0)).unwrap();
            assert!((back - pixel).norm() < 1e-8, "{pixel} came back as {back}");
        }
    }

    #[test]
    fn validation_names_the_bad_value() {
        let mut camera = lens();
        camera.fx = -1.0;
        assert!(camera.validate().unwrap_err().to_string().contains("positive"));
        let mut camera = lens();
        camera.cx = 5000.0;
        assert!(camera.validate().unwrap_err().to_string().contains("principal point"));
        let mut camera = lens();
        camera.distortion[0] = f64::NAN;
        assert!(camera.validate().unwrap_err().to_string().contains("finite"));
        assert!(lens().validate().is_ok());
    }
}
