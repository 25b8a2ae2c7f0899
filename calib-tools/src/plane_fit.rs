//! The detection table's plane from points measured on it in the camera frame (for example the
//! corners of a ChArUco board lying on the table): total least squares, the normal being the
//! direction of least spread of the points.

use crate::error::{CalibError, Result};
use faer::{Mat, Side};
use folio_core::Plane;
use nalgebra::{Point3, Vector3};

/// Points needed for a plane.
pub const MIN_PLANE_POINTS: usize = 3;

/// Point sets whose second principal spread is below this share of the first lie on a line.
const COLLINEAR_SPREAD: f64 = 1e-10;

/// A fitted plane and how well the points lie on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneFit {
    /// The plane, its normal pointing away from the camera (positive offset for a table in
    /// front of it).
    pub plane: Plane,
    /// RMS distance of the points from the plane, millimetres.
    pub rms_mm: f64,
    /// Largest distance of a point from the plane, millimetres.
    pub max_mm: f64,
}

/// Fits a plane to three or more points in the camera frame (metres).
pub fn fit_plane(points: &[Point3<f64>]) -> Result<PlaneFit> {
    if points.len() < MIN_PLANE_POINTS {
        return Err(CalibError::TooFew {
            what: "points on the table",
            got: points.len(),
            need: MIN_PLANE_POINTS,
        });
    }
    if let Some(i) = points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(CalibError::NotFinite(format!("table point {i}")));
    }
    let centroid = Point3::from(points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / points.len() as f64);
    let mut scatter = Mat::<f64>::zeros(3, 3);
    for p in points {
        let d = p - centroid;
        for r in 0..3 {
            for c in 0..3 {
                scatter[(r, c)] += d[r] * d[c];
            }
        }
    }
    let eigen = scatter
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| CalibError::Degenerate("the table points' scatter has no eigendecomposition".into()))?;
    let spreads = eigen.S().column_vector();
    let (middle, largest) = (spreads[1], spreads[2]);
    if largest <= 0.0 {
        return Err(CalibError::Degenerate("all table points are the same point".into()));
    }
    if middle <= COLLINEAR_SPREAD * largest {
        return Err(CalibError::Degenerate(
            "the table points lie on one line: a plane needs points off it".into(),
        ));
    }
    let least = eigen.U().col(0);
    let mut normal = Vector3::new(least[0], least[1], least[2]);
    if normal.dot(&centroid.coords) < 0.0 {
        normal = -normal;
    }
    let plane = Plane::new(normal, &centroid).map_err(|e| CalibError::Degenerate(e.to_string()))?;
    let distances: Vec<f64> = points.iter().map(|p| plane.signed_distance(p).abs()).collect();
    let rms = (distances.iter().map(|d| d * d).sum::<f64>() / distances.len() as f64).sqrt();
    Ok(PlaneFit {
        plane,
        rms_mm: rms * 1e3,
        max_mm: distances.iter().copied().fold(0.0, f64::max) * 1e3,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use folio_core::Rigid3;

    #[test]
    fn recovers_a_tilted_table_from_board_corners() {
        let cam_t_table = Rigid3::from_rotation_vector(Vector3::new(2.9, 0.2, 0.1), Vector3::new(0.05, -0.03, 0.92));
        let corners: Vec<Point3<f64>> = (0..6)
            .flat_map(|i| (0..4).map(move |j| Point3::new(0.03 * f64::from(i), 0.03 * f64::from(j), 0.0)))
            .map(|p| cam_t_table.apply(&p))
            .collect();
        let fit = fit_plane(&corners).unwrap();
        let true_normal = cam_t_table.rotation() * Vector3::z();
        assert!(fit.plane.normal().cross(&true_normal).norm() < 1e-12);
        assert!(fit.plane.offset() > 0.0 && fit.rms_mm < 1e-9);
        assert!(
            fit.plane
                .signed_distance(&Point3::from(cam_t_table.translation()))
                .abs()
                < 1e-12
        );
    }

    #[test]
    fn refuses_too_few_collinear_repeated_and_nan_points() {
        let p = |x: f64, y: f64, z: f64| Point3::new(x, y, z);
        let too_few = fit_plane(&[p(0.0, 0.0, 1.0), p(0.1, 0.0, 1.0)])
            .unwrap_err()
            .to_string();
        assert!(too_few.contains("2 given, at least 3"), "{too_few}");
        let line = fit_plane(&[p(0.0, 0.0, 1.0), p(0.1, 0.1, 1.0), p(0.2, 0.2, 1.0), p(0.3, 0.3, 1.0)]).unwrap_err();
        assert!(line.to_string().contains("one line"), "{line}");
        let same = fit_plane(&[p(0.1, 0.0, 1.0); 4]).unwrap_err();
        assert!(same.to_string().contains("same point"), "{same}");
        let nan = fit_plane(&[p(0.0, 0.0, 1.0), p(f64::NAN, 0.0, 1.0), p(0.0, 0.1, 1.0)]).unwrap_err();
        assert!(nan.to_string().contains("table point 1"), "{nan}");
    }
}
