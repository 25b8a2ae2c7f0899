//! Folio's shared domain types: 2D similarity poses between image frames and the
//! located-fragment record that commands print. Heavy dependencies (OpenCV, ONNX Runtime)
//! stay out of this crate so that every other crate can use it.

pub mod located;
pub mod pose;

pub use located::Located;
pub use pose::Similarity2;
