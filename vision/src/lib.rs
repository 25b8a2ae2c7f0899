//! Folio's vision layer: reading fragment and template images, extracting and matching local
//! features, fitting a robust similarity pose, verifying it against the template's pixels,
//! and caching template features on disk. Experiments and reports live in `folio-eval`;
//! the command line lives in `folio`.

pub mod cache;
pub mod dense;
pub mod error;
pub mod frame_source;
pub mod images;
pub mod learned;
pub mod locate_batch;
pub mod matcher;
pub mod methods;
pub mod morphology;
pub mod onnx;
pub mod pose_fit;
pub mod pose_polish;
pub mod registry;
pub mod resize;
pub mod segment;
pub mod shrunk_template;
pub mod sift;
pub mod verify;
pub mod warp;

pub use error::VisionError;
pub use images::{FragmentImage, Template};
pub use matcher::{Matcher, StageRun, TemplateIndex};
pub use registry::{available_methods, method_by_name, DEFAULT_METHOD};
