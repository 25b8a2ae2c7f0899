//! The error type of the vision layer. Every variant names the file or the input it is about,
//! so that a command can print it as one line.

use std::path::PathBuf;

/// What went wrong while reading an image or locating a fragment.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// A frame source cannot give frames: it has none, or it was lost.
    #[error("{source_name}: {problem}")]
    FrameSource {
        /// The source (a folder, a camera).
        source_name: String,
        /// What is wrong.
        problem: String,
    },
    /// The file could not be read from disk.
    #[error("{path}: cannot read the file: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// The file is larger, or declares more pixels, than the image limits allow.
    #[error(transparent)]
    TooLarge(#[from] folio_core::image_limits::ImageLimitError),
    /// The file was read but is not an image OpenCV can decode (corrupt or unknown format).
    #[error("{path}: not a readable image (corrupt or unsupported format)")]
    Decode {
        /// The file.
        path: PathBuf,
    },
    /// The fragment's mask is unusable.
    #[error("{name}: {problem}")]
    BadMask {
        /// The fragment (file name or label).
        name: String,
        /// What is wrong with the mask, and what to do.
        problem: String,
    },
    /// The fragment image is larger than the template it is to be located in.
    #[error("{name}: the fragment ({fragment_w}x{fragment_h} px) is larger than the template ({template_w}x{template_h} px)")]
    FragmentLargerThanTemplate {
        /// The fragment.
        name: String,
        /// Fragment width in pixels.
        fragment_w: i32,
        /// Fragment height in pixels.
        fragment_h: i32,
        /// Template width in pixels.
        template_w: i32,
        /// Template height in pixels.
        template_h: i32,
    },
    /// The template is too small to hold a page.
    #[error("{name}: the template is {width}x{height} px; a page needs at least {min} px a side")]
    TemplateTooSmall {
        /// The template.
        name: String,
        /// Width in pixels.
        width: i32,
        /// Height in pixels.
        height: i32,
        /// The least side allowed.
        min: i32,
    },
    /// The template gives no local features, so nothing can be matched against it.
    #[error("{name}: the template has no usable features (blank or uniform image)")]
    TemplateWithoutFeatures {
        /// The template.
        name: String,
    },
    /// A camera image cannot be segmented into fragments.
    #[error("cannot segment: {problem}")]
    Segment {
        /// Why.
        problem: String,
    },
    /// ONNX Runtime could not be loaded (missing or unusable library).
    #[error("{problem}")]
    OnnxRuntime {
        /// What is missing or wrong, with the command that installs it.
        problem: String,
    },
    /// A model file is not in the model store.
    #[error("model {path} not found; run {fetch} to install it")]
    ModelMissing {
        /// Where the model was looked for.
        path: PathBuf,
        /// The command that installs it.
        fetch: &'static str,
    },
    /// A model file could not be opened or run.
    #[error("model {path}: {problem}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// What went wrong.
        problem: String,
    },
    /// `--method` named something that is not built.
    #[error("unknown method '{name}'; available: {available}")]
    UnknownMethod {
        /// The name asked for.
        name: String,
        /// The names that exist, comma separated.
        available: String,
    },
    /// The on-disk feature cache could not be written or read.
    #[error("feature cache {path}: {problem}")]
    Cache {
        /// The cache file.
        path: PathBuf,
        /// What went wrong.
        problem: String,
    },
    /// An OpenCV call failed.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}
