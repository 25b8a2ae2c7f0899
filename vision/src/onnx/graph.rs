//! One model of the store, opened in ONNX Runtime, with errors that name its file.

use super::runtime::open_session;
use super::ModelStore;
use crate::VisionError;
use ort::session::Session;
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

/// Turns ONNX Runtime's errors into ones that name the model at `path`.
pub fn model_error(path: &Path) -> impl Fn(ort::Error) -> VisionError + '_ {
    move |e| VisionError::Model {
        path: path.to_path_buf(),
        problem: e.to_string(),
    }
}
