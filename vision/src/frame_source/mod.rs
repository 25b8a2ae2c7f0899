//! Camera frames from whatever gives them, behind one trait, so that the pipeline runs the same
//! on recorded frames, on USB cameras and video through OpenCV's videoio, on GigE Vision and
//! USB3 Vision cameras through aravis ([`GenicamCamera`]), and on the virtual workcell's camera.
//!
//! A source gives BGR frames one at a time. `Ok(None)` means it has no more (a folder at its
//! end); an error names the source and what went wrong, and the frames given before it stay as
//! they were: a caller keeps what it has and may try again or stop.

use crate::images::read_bgr;
use crate::VisionError;
use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio;
use std::path::{Path, PathBuf};

mod genicam;
pub use genicam::{discover_genicam, GenicamCamera, GenicamDevice, DEFAULT_FRAME_TIMEOUT};

/// File endings read as frames in a folder.
const FRAME_EXTENSIONS: [&str; 7] = ["png", "jpg", "jpeg", "tif", "tiff", "bmp", "webp"];

/// Something that gives camera frames.
pub trait FrameSource {
    /// What the frames come from, for messages.
    fn describe(&self) -> String;

    /// The next frame (8-bit BGR), or `None` when there are no more.
    fn grab(&mut self) -> Result<Option<Mat>, VisionError>;
}

/// One image file, read afresh at every grab: a camera looking at a scene that changes only
/// when the file is replaced.
pub struct StillImage {
    path: PathBuf,
}

impl StillImage {
    /// The image at `path` (read at each grab, within the image limits).
    pub fn new(path: &Path) -> Self {
        Self { path: path.to_owned() }
    }
}

impl FrameSource for StillImage {
    fn describe(&self) -> String {
        self.path.display().to_string()
    }

    fn grab(&mut self) -> Result<Option<Mat>, VisionError> {
        read_bgr(&self.path).map(Some)
    }
}

/// The images of a folder, in name order, each once: recorded frames played back.
pub struct ImageFolder {
    folder: PathBuf,
    files: Vec<PathBuf>,
    next: usize,
}

impl ImageFolder {
    /// The image files of `folder` (by their endings: PNG, JPEG, TIFF, BMP, WebP); an error
    /// when it cannot be listed or holds none.
    pub fn open(folder: &Path) -> Result<Self, VisionError> {
        let refuse = |problem: String| VisionError::FrameSource {
            source_name: folder.display().to_string(),
            problem,
        };
        let entries = std::fs::read_dir(folder).map_err(|e| refuse(format!("cannot list the folder: {e}")))?;
        let mut files = Vec::new();
        for entry in entries {
            let path = entry
                .map_err(|e| refuse(format!("cannot list the folder: {e}")))?
                .path();
            let is_frame = path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| FRAME_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()));
            if is_frame && path.is_file() {
                files.push(path);
            }
        }
        if files.is_empty() {
            return Err(refuse(format!("no image files ({})", FRAME_EXTENSIONS.join(", "))));
        }
        files.sort();
        Ok(Self {
            folder: folder.to_owned(),
            files,
            next: 0,
        })
    }

    /// How many frames the folder holds.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// Whether it holds none (never, once opened).
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}

impl FrameSource for ImageFolder {
    fn describe(&self) -> String {
        format!("{} ({} frames)", self.folder.display(), self.files.len())
    }

    /// The next file's frame; a file that cannot be read is an error naming it, and the next
    /// grab goes on with the file after it.
    fn grab(&mut self) -> Result<Option<Mat>, VisionError> {
        let Some(path) = self.files.get(self.next) else {
            return Ok(None);
        };
        self.next += 1;
        read_bgr(path).map(Some)
    }
}

/// What a [`Video`] reads from.
#[derive(Debug, Clone, PartialEq)]
pub enum VideoInput {
    /// A camera by its number: `/dev/video<N>` on Linux (V4L2).
    Device(i32),
    /// A video file, or a stream's URL.
    File(PathBuf),
}

/// A USB camera or a video through OpenCV's videoio. A camera that stops giving frames is
/// lost (an error); a file that does has ended (`None`).
pub struct Video {
    input: VideoInput,
    capture: videoio::VideoCapture,
}

impl Video {
    /// Opens `input`; an error names it when OpenCV cannot.
    pub fn open(input: VideoInput) -> Result<Self, VisionError> {
        let name = describe_input(&input);
        let refuse = |problem: String| VisionError::FrameSource {
            source_name: name.clone(),
            problem,
        };
        let capture = match &input {
            VideoInput::Device(index) => videoio::VideoCapture::new(*index, videoio::CAP_V4L2),
            VideoInput::File(path) => videoio::VideoCapture::from_file(path, videoio::CAP_ANY),
        }
        .map_err(|e| refuse(format!("OpenCV cannot open it: {e}")))?;
        if !capture.is_opened().map_err(|e| refuse(e.to_string()))? {
            return Err(refuse(
                "OpenCV cannot open it (no such device or file, or no backend reads it)".into(),
            ));
        }
        Ok(Self { input, capture })
    }
}

fn describe_input(input: &VideoInput) -> String {
    match input {
        VideoInput::Device(index) => format!("camera {index} (/dev/video{index})"),
        VideoInput::File(path) => path.display().to_string(),
    }
}

impl FrameSource for Video {
    fn describe(&self) -> String {
        describe_input(&self.input)
    }

    fn grab(&mut self) -> Result<Option<Mat>, VisionError> {
        let mut frame = Mat::default();
        let read = self.capture.read(&mut frame).map_err(|e| VisionError::FrameSource {
            source_name: self.describe(),
            problem: format!("reading a frame failed: {e}"),
        })?;
        if read && !frame.empty() {
            return Ok(Some(frame));
        }
        match self.input {
            VideoInput::File(_) => Ok(None),
            VideoInput::Device(_) => Err(VisionError::FrameSource {
                source_name: self.describe(),
                problem: "the camera gives no more frames (unplugged or lost)".into(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Scalar, Size, CV_8UC3};

    /// The next frame's top-left blue value.
    fn first_blue(source: &mut dyn FrameSource) -> u8 {
        source
            .grab()
            .unwrap()
            .unwrap()
            .at_2d::<opencv::core::Vec3b>(0, 0)
            .unwrap()[0]
    }

    fn write_frame(path: &Path, value: f64) {
        let image = Mat::new_rows_cols_with_default(40, 60, CV_8UC3, Scalar::all(value)).unwrap();
        assert!(opencv::imgcodecs::imwrite(path, &image, &opencv::core::Vector::new()).unwrap());
    }

    #[test]
    fn a_folder_plays_its_frames_in_name_order_and_a_bad_one_is_named_without_losing_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        write_frame(&dir.path().join("frame-002.png"), 20.0);
        write_frame(&dir.path().join("frame-001.png"), 10.0);
        std::fs::write(dir.path().join("frame-003.png"), b"not a png").unwrap();
        write_frame(&dir.path().join("frame-004.png"), 40.0);
        std::fs::write(dir.path().join("notes.txt"), b"ignored").unwrap();
        let mut source = ImageFolder::open(dir.path()).unwrap();
        assert_eq!(source.len(), 4);
        let first = source.grab().unwrap().unwrap();
        assert_eq!(first.at_2d::<opencv::core::Vec3b>(0, 0).unwrap()[0], 10);
        let second = source.grab().unwrap().unwrap();
        let error = source.grab().unwrap_err().to_string();
        assert!(error.contains("frame-003.png"), "{error}");
        assert_eq!(
            second.at_2d::<opencv::core::Vec3b>(0, 0).unwrap()[0],
            20,
            "the frame given stays"
        );
        assert_eq!(first_blue(&mut source), 40);
        assert!(source.grab().unwrap().is_none());
    }

    #[test]
    fn an_empty_or_missing_folder_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let error = ImageFolder::open(dir.path()).err().unwrap().to_string();
        assert!(error.contains("no image files"), "{error}");
        let missing = dir.path().join("nowhere");
        let error = ImageFolder::open(&missing).err().unwrap().to_string();
        assert!(error.contains("nowhere") && error.contains("cannot list"), "{error}");
    }

    #[test]
    fn a_video_file_plays_through_videoio_to_its_end() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("table.avi");
        let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
        let mut writer = videoio::VideoWriter::new(&path, fourcc, 10.0, Size::new(64, 48), true).unwrap();
        assert!(writer.is_opened().unwrap(), "OpenCV writes MJPEG");
        for k in 0..12 {
            let frame = Mat::new_rows_cols_with_default(48, 64, CV_8UC3, Scalar::all(f64::from(k * 20))).unwrap();
            writer.write(&frame).unwrap();
        }
        writer.release().unwrap();
        let mut video = Video::open(VideoInput::File(path.clone())).unwrap();
        let mut seen = Vec::new();
        while let Some(frame) = video.grab().unwrap() {
            assert_eq!((frame.cols(), frame.rows()), (64, 48));
            seen.push(i32::from(frame.at_2d::<opencv::core::Vec3b>(24, 32).unwrap()[1]));
        }
        assert_eq!(seen.len(), 12);
        assert!(seen.windows(2).all(|w| w[1] > w[0]), "frames in order: {seen:?}");
        let missing = Video::open(VideoInput::File(dir.path().join("none.avi")))
            .err()
            .unwrap()
            .to_string();
        assert!(missing.contains("none.avi"), "{missing}");
        let no_camera = Video::open(VideoInput::Device(63)).err().unwrap().to_string();
        assert!(no_camera.contains("/dev/video63"), "{no_camera}");
    }

    #[test]
    fn a_still_image_is_read_afresh_at_every_grab() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("table.png");
        write_frame(&path, 10.0);
        let mut source = StillImage::new(&path);
        assert_eq!(first_blue(&mut source), 10);
        write_frame(&path, 30.0);
        assert_eq!(first_blue(&mut source), 30);
        std::fs::remove_file(&path).unwrap();
        assert!(source.grab().unwrap_err().to_string().contains("table.png"));
    }
}
