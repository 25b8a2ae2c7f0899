//! What the RANSAC loops of the homography and hand-eye solvers share: how many random minimal
//! samples it takes to draw one free of outliers.

/// Draws of `sample_size` items needed to see an all-inlier sample with probability
/// `confidence`, when `inlier_share` of the items are inliers.
pub fn draws_needed(inlier_share: f64, sample_size: usize, confidence: f64) -> usize {
    let all_inliers = inlier_share.powi(sample_size as i32);
    if all_inliers >= 1.0 {
        return 1;
    }
    if all_inliers <= 0.0 {
        return usize::MAX;
    }
    ((1.0 - confidence).ln() / (1.0 - all_inliers).ln()).ceil().max(1.0) as usize
}
