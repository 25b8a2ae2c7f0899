//! The answer to "where does this fragment belong in the template?", as every matcher
//! returns it and as `folio locate` prints it.

use crate::Similarity2;
use serde::{Deserialize, Serialize};

/// A fragment located in the template: the pose `template_T_fragment` and the evidence for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Located {
    /// Maps fragment pixels to template pixels.
    pub pose: Similarity2,
    /// Feature correspondences consistent with the pose.
    pub inliers: usize,
    /// Normalised cross-correlation between the fragment's pixels and the template region
    /// under the pose, in [-1, 1]; higher is better. `None` when the method does not verify.
    pub verification: Option<f64>,
}
