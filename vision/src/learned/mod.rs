//! Learned local features through ONNX Runtime: the networks' pre- and post-processing
//! ([`xfeat`]) and matching their descriptors ([`mutual_nn`]).

pub mod mutual_nn;
pub mod xfeat;
