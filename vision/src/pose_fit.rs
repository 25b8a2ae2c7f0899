//! Robust similarity fitting: `dst ≈ s·R(θ)·src + t` from point correspondences with outliers,
//! by RANSAC with Levenberg–Marquardt refinement on the inliers (OpenCV's
//! `estimateAffinePartial2D`), and sequential RANSAC for several competing hypotheses.

use crate::VisionError;
use folio_core::Similarity2;
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Vector};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

/// RANSAC settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RansacParams {
    /// Largest residual, in destination pixels, that counts as an inlier.
    pub threshold_px: f64,
    /// Most random samples drawn.
    pub max_iterations: usize,
    /// Probability of drawing at least one outlier-free sample.
    pub confidence: f64,
    /// Levenberg–Marquardt iterations on the inliers after RANSAC.
    pub refine_iterations: usize,
    /// Fewest inliers for a pose to count.
    pub min_inliers: usize,
}

impl Default for RansacParams {
    fn default() -> Self {
        // OpenCV's defaults for estimateAffinePartial2D.
        Self {
            threshold_px: 3.0,
            max_iterations: 2000,
            confidence: 0.99,
            refine_iterations: 10,
            min_inliers: 4,
        }
    }
}

/// A fitted pose `dst_T_src` and which correspondences support it.
#[derive(Debug, Clone)]
pub struct PoseFit {
    /// Maps source points to destination points.
    pub pose: Similarity2,
    /// One flag per correspondence given to the fit.
    pub inliers: Vec<bool>,
}

impl PoseFit {
    /// Number of inliers.
    pub fn inlier_count(&self) -> usize {
        self.inliers.iter().filter(|&&inlier| inlier).count()
    }
}

/// Fits `dst ≈ s·R·src + t` robustly. `None` when there are too few correspondences or
/// inliers, or when RANSAC finds no consistent pose.
pub fn fit_similarity(src: &[Point2f], dst: &[Point2f], params: &RansacParams) -> Result<Option<PoseFit>, VisionError> {
    if src.len() != dst.len() || src.len() < params.min_inliers.max(2) {
        return Ok(None);
    }
    let from = Vector::<Point2f>::from_slice(src);
    let to = Vector::<Point2f>::from_slice(dst);
    let mut inlier_mask = Mat::default();
    let affine = calib3d::estimate_affine_partial_2d(
        &from,
        &to,
        &mut inlier_mask,
        calib3d::RANSAC,
        params.threshold_px,
        params.max_iterations,
        params.confidence,
        params.refine_iterations,
    )?;
    if affine.empty() {
        return Ok(None);
    }
    let row = |r: i32| -> Result<[f64; 3], VisionError> {
        Ok([
            *affine.at_2d::<f64>(r, 0)?,
            *affine.at_2d::<f64>(r, 1)?,
            *affine.at_2d::<f64>(r, 2)?,
        ])
    };
    let Ok(pose) = Similarity2::from_affine_rows([row(0)?, row(1)?]) else {
        return Ok(None);
    };
    let inliers: Vec<bool> = inlier_mask.data_bytes()?.iter().map(|&flag| flag != 0).collect();
    let fit = PoseFit { pose, inliers };
    Ok((fit.inlier_count() >= params.min_inliers).then_some(fit))
}

/// Sequential RANSAC: fits a pose, removes its inliers, and fits again, up to `max_hypotheses`
/// poses, strongest first. Each fit (whose `inliers` refers to the full input) goes to `on_fit`
/// as soon as it is found; `on_fit` returns `true` to stop, so that no time is spent on
/// further hypotheses once one is good enough.
pub fn fit_hypotheses(
    src: &[Point2f],
    dst: &[Point2f],
    params: &RansacParams,
    max_hypotheses: usize,
    mut on_fit: impl FnMut(PoseFit) -> Result<bool, VisionError>,
) -> Result<(), VisionError> {
    let mut remaining: Vec<usize> = (0..src.len()).collect();
    for _ in 0..max_hypotheses {
        let sub_src: Vec<Point2f> = remaining.iter().map(|&i| src[i]).collect();
        let sub_dst: Vec<Point2f> = remaining.iter().map(|&i| dst[i]).collect();
        let Some(fit) = fit_similarity(&sub_src, &sub_dst, params)? else {
            break;
        };
        let mut inliers = vec![false; src.len()];
        for (position, &index) in remaining.iter().enumerate() {
            inliers[index] = fit.inliers[position];
        }
        remaining.retain(|&index| !inliers[index]);
        if on_fit(PoseFit {
            pose: fit.pose,
            inliers,
        })? {
            break;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use rand::{Rng, SeedableRng};

    fn apply(pose: &Similarity2, p: Point2f) -> Point2f {
        let q = pose.apply(Point2::new(p.x as f64, p.y as f64));
        Point2f::new(q.x as f32, q.y as f32)
    }

    #[test]
    fn recovers_a_similarity_among_outliers() {
        let truth = Similarity2::new(0.45, 1.3, 300.0, 120.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut src = Vec::new();
        let mut dst = Vec::new();
        for i in 0..200 {
            let p = Point2f::new(rng.gen_range(0.0..400.0), rng.gen_range(0.0..400.0));
            src.push(p);
            if i % 3 == 0 {
                let q = apply(&truth, p);
                dst.push(Point2f::new(
                    q.x + rng.gen_range(-0.5..0.5),
                    q.y + rng.gen_range(-0.5..0.5),
                ));
            } else {
                dst.push(Point2f::new(rng.gen_range(0.0..800.0), rng.gen_range(0.0..800.0)));
            }
        }
        let fit = fit_similarity(&src, &dst, &RansacParams::default())
            .expect("fit")
            .expect("a pose");
        assert!((fit.pose.scale() - 0.45).abs() < 0.01, "scale {}", fit.pose.scale());
        assert!(
            (fit.pose.angle_rad() - 1.3).abs() < 0.01,
            "angle {}",
            fit.pose.angle_rad()
        );
        let corner = apply(&fit.pose, Point2f::new(400.0, 400.0));
        let expected = apply(&truth, Point2f::new(400.0, 400.0));
        assert!((corner.x - expected.x).hypot(corner.y - expected.y) < 1.5);
        assert!(fit.inlier_count() >= 60);
    }

    #[test]
    fn sequential_ransac_finds_two_motions() {
        let first = Similarity2::new(1.0, 0.2, 50.0, 0.0);
        let second = Similarity2::new(2.0, -1.0, -400.0, 900.0);
        let mut src = Vec::new();
        let mut dst = Vec::new();
        for i in 0..60 {
            let p = Point2f::new((i * 37 % 300) as f32, (i * 53 % 290) as f32);
            src.push(p);
            dst.push(apply(if i < 40 { &first } else { &second }, p));
        }
        let mut fits = Vec::new();
        fit_hypotheses(&src, &dst, &RansacParams::default(), 3, |fit| {
            fits.push(fit);
            Ok(false)
        })
        .expect("fit");
        assert!(fits.len() >= 2);
        assert!((fits[0].pose.scale() - 1.0).abs() < 1e-3);
        assert!((fits[1].pose.scale() - 2.0).abs() < 1e-3);
    }

    #[test]
    fn sequential_ransac_stops_when_asked() {
        let pose = Similarity2::new(1.0, 0.2, 50.0, 0.0);
        let src: Vec<Point2f> = (0..30)
            .map(|i| Point2f::new((i * 37 % 300) as f32, (i * 53 % 290) as f32))
            .collect();
        let dst: Vec<Point2f> = src.iter().map(|&p| apply(&pose, p)).collect();
        let mut calls = 0;
        fit_hypotheses(&src, &dst, &RansacParams::default(), 5, |_| {
            calls += 1;
            Ok(true)
        })
        .expect("fit");
        assert_eq!(calls, 1);
    }

    #[test]
    fn too_few_points_give_no_pose() {
        let p = [Point2f::new(0.0, 0.0), Point2f::new(1.0, 1.0)];
        assert!(fit_similarity(&p, &p, &RansacParams::default()).expect("fit").is_none());
    }
}
