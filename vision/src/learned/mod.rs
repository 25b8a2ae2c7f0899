//! Learned local features through ONNX Runtime: the networks' pre- and post-processing
//! ([`xfeat`], [`disk`], [`aliked`], [`superpoint`], sharing [`keypoints`] and, for the cell
//! networks, `cells`) and matching their descriptors, by mutual nearest neighbour
//! ([`mutual_nn`]) or by a learned matcher ([`glue`]: LightGlue, SuperGlue); and the
//! detector-free matcher [`se2loftr`], which matches two images directly.

pub mod aliked;
mod cells;
pub mod disk;
pub mod glue;
pub mod keypoints;
pub mod mutual_nn;
pub mod se2loftr;
pub mod superpoint;
pub mod xfeat;
