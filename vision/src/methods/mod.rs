//! The localisation methods, one module each, all behind [`crate::Matcher`].

pub mod robust_sift;
pub mod sift_nn;
pub mod xfeat_mnn;
