//! One model of the store, opened in ONNX Runtime, with errors that name its file.

use super::runtime::open_session;
use super::ModelStore;
use crate::VisionError;
use ndarray::{Array4, ArrayViewD};
use ort::session::Session;
use ort::value::TensorRef;
use std::path::{Path, PathBuf};

/// An opened model file.
pub struct Graph {
    session: Session,
    path: PathBuf,
}

impl Graph {
    /// Opens `file` of `store`, to run on `threads` CPU threads.
    pub fn open(store: &ModelStore, file: &str, threads: usize) -> Result<Self, VisionError> {
        let path = store.model_path(file)?;
        Ok(Self {
            session: open_session(&path, threads)?,
            path,
        })
    }

    /// Runs a graph of one input, `input`, and hands every output, in order, to `read`; a
    /// problem `read` reports (an unexpected shape, say) becomes an error naming the model.
    pub fn run_image<T>(
        &mut self,
        input: &Array4<f32>,
        read: impl FnOnce(&[ArrayViewD<'_, f32>]) -> Result<T, String>,
    ) -> Result<T, VisionError> {
        let error = model_error(&self.path);
        let outputs = self
            .session
            .run(ort::inputs![TensorRef::from_array_view(input).map_err(&error)?])
            .map_err(&error)?;
        let arrays = (0..outputs.len())
            .map(|i| outputs[i].try_extract_array::<f32>())
            .collect::<Result<Vec<_>, _>>()
            .map_err(&error)?;
        read(&arrays).map_err(|problem| VisionError::Model {
            path: self.path.clone(),
            problem,
        })
    }

    /// The session to run, and the model's path for its errors ([`model_error`]).
    pub fn parts(&mut self) -> (&mut Session, &Path) {
        (&mut self.session, &self.path)
    }

    /// An error about this model's inputs or outputs.
    pub fn error(&self, problem: impl std::fmt::Display) -> VisionError {
        VisionError::Model {
            path: self.path.clone(),
            problem: problem.to_string(),
        }
    }
}

/// An output's values in order, for [`Graph::run_image`]'s reader (ONNX Runtime's outputs are
/// contiguous; anything else is reported, not copied).
pub fn contiguous<'a>(output: &'a ArrayViewD<'_, f32>) -> Result<&'a [f32], String> {
    output
        .as_slice()
        .ok_or_else(|| format!("an output of shape {:?} is not contiguous", output.shape()))
}

/// Turns ONNX Runtime's errors into ones that name the model at `path`.
pub fn model_error(path: &Path) -> impl Fn(ort::Error) -> VisionError + '_ {
    move |e| VisionError::Model {
        path: path.to_path_buf(),
        problem: e.to_string(),
    }
}
