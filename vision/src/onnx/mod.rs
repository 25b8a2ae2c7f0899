//! Learned models through ONNX Runtime: loading the runtime library once per process
//! ([`runtime`]), finding model files in the model store ([`store`]) and opening them
//! ([`graph`]). Both are filled by
//! `scripts/models/fetch.py`, which the README's set-up runs; nothing is downloaded at run time.

pub mod graph;
pub mod runtime;
pub mod store;

pub use graph::{contiguous, model_error, Graph};
pub use store::ModelStore;

/// The command that installs ONNX Runtime and the models, named in every "missing" error.
pub const FETCH_COMMAND: &str = "scripts/models/fetch.py";
