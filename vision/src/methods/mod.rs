//! The localisation methods, one module each, all behind [`crate::Matcher`].

pub mod learned;
pub mod robust_sift;
pub mod sift_nn;
mod turned_search;
