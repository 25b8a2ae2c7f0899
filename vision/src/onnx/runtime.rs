//! ONNX Runtime is loaded dynamically (`ort`'s `load-dynamic`), from `$ORT_DYLIB_PATH` or from
//! where `scripts/models/fetch.py` puts it, once per process; sessions are opened on the one
//! environment.

use super::FETCH_COMMAND;
use crate::VisionError;
use ort::environment::Environment;
use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The ONNX Runtime release Folio is built against (`ort`'s `api-31` needs 1.31 or later).
pub const RUNTIME_VERSION: &str = "1.32.0";

static ENVIRONMENT: OnceLock<Result<Environment, String>> = OnceLock::new();

/// Where the ONNX Runtime library is looked for: `$ORT_DYLIB_PATH`, else
/// `~/.cache/folio/onnxruntime-1.32.0/libonnxruntime.so.1.32.0`.
pub fn runtime_library_path() -> Option<PathBuf> {
    if let Some(path) = std::env::var_os("ORT_DYLIB_PATH") {
        return Some(PathBuf::from(path));
    }
    dirs::cache_dir().map(|cache| {
        cache
            .join("folio")
            .join(format!("onnxruntime-{RUNTIME_VERSION}"))
            .join(format!("libonnxruntime.so.{RUNTIME_VERSION}"))
    })
}

/// The ONNX Runtime library file, or why there is none where it is looked for, with the
/// command that installs it.
pub fn installed_runtime_library() -> Result<PathBuf, String> {
    let path = runtime_library_path().ok_or_else(|| {
        format!("no cache directory to find ONNX Runtime in; set ORT_DYLIB_PATH or run {FETCH_COMMAND}")
    })?;
    if !path.is_file() {
        return Err(format!(
            "ONNX Runtime library {} not found; run {FETCH_COMMAND} (or set ORT_DYLIB_PATH)",
            path.display()
        ));
    }
    Ok(path)
}

fn load_environment() -> Result<Environment, String> {
    let path = installed_runtime_library()?;
    let builder = ort::init_from(&path).map_err(|e| format!("{}: cannot load ONNX Runtime: {e}", path.display()))?;
    builder
        .with_name("folio")
        .build()
        .map_err(|e| format!("{}: cannot start ONNX Runtime: {e}", path.display()))
}

/// The process's ONNX Runtime environment, loaded on first use.
fn environment() -> Result<&'static Environment, VisionError> {
    ENVIRONMENT
        .get_or_init(load_environment)
        .as_ref()
        .map_err(|problem| VisionError::OnnxRuntime {
            problem: problem.clone(),
        })
}

/// Opens `model` for inference on `threads` CPU threads, with all graph optimisations.
/// Errors name the runtime library or the model file.
///
/// The threads sleep between runs instead of spinning: Folio's own work between runs (mutual
/// nearest neighbours on rayon's threads, verification, segmentation's full-resolution steps)
/// needs the same cores. On 2 cores this made `xfeat-mnn` about 10 % faster per fragment and
/// left U²-NetP's time per frame as it was.
pub fn open_session(model: &Path, threads: usize) -> Result<Session, VisionError> {
    let environment = environment()?;
    let model_error = |e: ort::Error| VisionError::Model {
        path: model.to_path_buf(),
        problem: e.to_string(),
    };
    Session::builder(environment)
        .map_err(model_error)?
        .with_optimization_level(GraphOptimizationLevel::Level3)
        .map_err(|e| model_error(e.into()))?
        .with_intra_threads(threads.max(1))
        .map_err(|e| model_error(e.into()))?
        .with_intra_op_spinning(false)
        .map_err(|e| model_error(e.into()))?
        .commit_from_file(model)
        .map_err(model_error)
}
