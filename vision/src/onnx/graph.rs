//! One model of the store, opened in ONNX Runtime, with errors that name its file.

use super::runtime::open_session;
use super::ModelStore;
use crate::VisionError;
use ndarray::{Array4, ArrayView, ArrayViewD, Dimension};
use ort::session::{RunOptions, Session, SessionInputValue};
use ort::value::{PrimitiveTensorElementType, TensorRef};
use std::fmt::Debug;
use std::path::{Path, PathBuf};

/// Input values (pixels of a one-channel image) above which a run of a graph with inputs of
/// varying size hands its extra memory back: a template page (1600 px on its longer side, 1.8
/// megapixels for A4) is above, fragments (rarely over 800 px a side) below.
const LARGE_INPUT_VALUES: usize = 1 << 20;

/// An opened model file.
pub struct Graph {
    session: Session,
    /// Options of a run that hands the memory it took beyond ONNX Runtime's first arena chunk
    /// back at its end (`None` for a graph whose inputs all have one size, U²-Net's 320×320).
    /// The arena would otherwise keep the largest run's memory for the session's life (about
    /// 4 GB for ALIKED on a 1600-pixel page); freeing it after every run costs time, though
    /// (about 50 of U²-NetP's 150 ms per frame, 3 of XFeat's 16 ms per fragment turn), so
    /// [`Graph::run_image`] does it only after large inputs, and [`Graph::run`] always.
    shrinking: Option<RunOptions>,
    /// Options of a run that keeps the arena.
    keeping: RunOptions,
    path: PathBuf,
}

impl Graph {
    /// Opens `file` of `store`, to run on `threads` CPU threads.
    pub fn open(store: &ModelStore, file: &str, threads: usize) -> Result<Self, VisionError> {
        let path = store.model_path(file)?;
        let session = open_session(&path, threads)?;
        let one_size = session.inputs().iter().all(|input| {
            input
                .dtype()
                .tensor_shape()
                .is_some_and(|shape| shape.iter().all(|&side| side >= 0))
        });
        let shrinking = if one_size {
            None
        } else {
            let mut options = RunOptions::new().map_err(model_error(&path))?;
            options
                .set("memory.enable_memory_arena_shrinkage", "cpu:0")
                .map_err(model_error(&path))?;
            Some(options)
        };
        Ok(Self {
            session,
            shrinking,
            keeping: RunOptions::new().map_err(model_error(&path))?,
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
        let large = input.len() > LARGE_INPUT_VALUES;
        let tensor = self.tensor(input)?;
        self.run_with([tensor], large, read)
    }

    /// Runs the graph on `inputs`, in the graph's order, and hands every output, in order, to
    /// `read`, as [`Graph::run_image`] does.
    pub fn run<const N: usize, T>(
        &mut self,
        inputs: [SessionInputValue<'_>; N],
        read: impl FnOnce(&[ArrayViewD<'_, f32>]) -> Result<T, String>,
    ) -> Result<T, VisionError> {
        self.run_with(inputs, true, read)
    }

    /// [`Graph::run`], handing the arena's extra memory back afterwards if `shrink` (and the
    /// graph's inputs vary in size).
    fn run_with<const N: usize, T>(
        &mut self,
        inputs: [SessionInputValue<'_>; N],
        shrink: bool,
        read: impl FnOnce(&[ArrayViewD<'_, f32>]) -> Result<T, String>,
    ) -> Result<T, VisionError> {
        let error = model_error(&self.path);
        let options = match &self.shrinking {
            Some(shrinking) if shrink => shrinking,
            _ => &self.keeping,
        };
        let outputs = self.session.run_with_options(inputs, options).map_err(&error)?;
        let arrays = (0..outputs.len())
            .map(|i| outputs[i].try_extract_array::<f32>())
            .collect::<Result<Vec<_>, _>>()
            .map_err(&error)?;
        read(&arrays).map_err(|problem| VisionError::Model {
            path: self.path.clone(),
            problem,
        })
    }

    /// An input for [`Graph::run`] that borrows `array` (which must be in standard layout), of
    /// `f32`, `i64` or another element type ONNX Runtime has.
    pub fn tensor<'a, T: PrimitiveTensorElementType + Clone + Debug + 'static, D: Dimension + 'static>(
        &self,
        array: impl Into<ArrayView<'a, T, D>>,
    ) -> Result<SessionInputValue<'a>, VisionError> {
        Ok(TensorRef::from_array_view(array.into())
            .map_err(model_error(&self.path))?
            .into())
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
