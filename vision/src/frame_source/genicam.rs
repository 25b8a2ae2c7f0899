//! GigE Vision and USB3 Vision cameras through GenICam, with aravis (Debian `libaravis-dev`
//! 0.8): discovery, exposure and gain, and a stream of frames that counts as lost when none
//! arrives in time or the camera stops answering its control channel.

use super::FrameSource;
use crate::VisionError;
use aravis::prelude::*;
use aravis::{AcquisitionMode, Aravis, Buffer, BufferStatus, Camera, PixelFormat, Stream};
use folio_core::image_limits::max_image_pixels;
use opencv::core::{self, Mat};
use opencv::imgproc;
use opencv::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

/// Buffers queued on a stream, so that frames keep arriving while one is converted.
const STREAM_BUFFERS: usize = 4;

/// How long a grab waits for a frame before the camera counts as lost, unless set otherwise.
pub const DEFAULT_FRAME_TIMEOUT: Duration = Duration::from_secs(2);

/// The longest single wait on the stream, so that a lost control channel ends a grab early.
const POP_SLICE: Duration = Duration::from_millis(200);

/// A GenICam camera that discovery found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GenicamDevice {
    /// The id to open it by.
    pub id: String,
    /// Its maker.
    pub vendor: String,
    /// Its model.
    pub model: String,
    /// `GigEVision` or `USB3Vision`.
    pub protocol: String,
    /// Its network address or USB path.
    pub address: String,
}

/// The one token aravis gives for its device list, which is global state in the library.
fn aravis_lock() -> Result<MutexGuard<'static, Aravis>, VisionError> {
    static TOKEN: OnceLock<Option<Mutex<Aravis>>> = OnceLock::new();
    let token = TOKEN
        .get_or_init(|| Aravis::initialize().ok().map(Mutex::new))
        .as_ref()
        .ok_or_else(|| VisionError::FrameSource {
            source_name: "GenICam discovery".into(),
            problem: "aravis was initialised by other code in this process".into(),
        })?;
    // The token holds no data, so a panic elsewhere while it was held left nothing broken.
    Ok(token.lock().unwrap_or_else(|poisoned| poisoned.into_inner()))
}

/// The GenICam cameras reachable now, on every network interface and USB bus aravis knows.
pub fn discover_genicam() -> Result<Vec<GenicamDevice>, VisionError> {
    let aravis = aravis_lock()?;
    let text = |s: &std::ffi::CStr| s.to_string_lossy().into_owned();
    Ok(aravis
        .get_device_list()
        .iter()
        .map(|device| GenicamDevice {
            id: text(&device.id),
            vendor: text(&device.vendor),
            model: text(&device.model),
            protocol: text(&device.protocol),
            address: text(&device.address),
        })
        .collect())
}

/// A GenICam camera streaming frames. Acquisition starts at the first grab and stops when it
/// is dropped.
pub struct GenicamCamera {
    id: String,
    camera: Camera,
    stream: Stream,
    control_lost: Arc<AtomicBool>,
    frame_timeout: Duration,
    acquiring: bool,
}

impl GenicamCamera {
    /// Opens the camera `id` (from [`discover_genicam`], or an IP address) for continuous
    /// acquisition; an error names it when it cannot be reached or its frames exceed the
    /// image limits.
    pub fn open(id: &str) -> Result<Self, VisionError> {
        let refuse = |problem: String| VisionError::FrameSource {
            source_name: format!("GenICam camera {id}"),
            problem,
        };
        let camera = {
            let _aravis = aravis_lock()?;
            Camera::new(Some(id)).map_err(|e| refuse(format!("cannot open it: {e}")))?
        };
        let (_, _, width, height) = camera
            .region()
            .map_err(|e| refuse(format!("cannot read its image size: {e}")))?;
        let pixels = u64::try_from(width).unwrap_or(0) * u64::try_from(height).unwrap_or(0);
        let limit = max_image_pixels().map_err(|e| refuse(e.to_string()))?;
        if pixels == 0 || pixels > limit {
            return Err(refuse(format!(
                "its frames are {width}×{height}, outside 1 to {limit} pixels"
            )));
        }
        camera
            .set_acquisition_mode(AcquisitionMode::Continuous)
            .map_err(|e| refuse(format!("cannot set continuous acquisition: {e}")))?;
        let payload = camera
            .payload()
            .map_err(|e| refuse(format!("cannot read its frame size in bytes: {e}")))?;
        let stream = camera
            .create_stream()
            .map_err(|e| refuse(format!("cannot open its stream: {e}")))?;
        for _ in 0..STREAM_BUFFERS {
            stream.push_buffer(Buffer::new_allocate(payload as usize));
        }
        let control_lost = Arc::new(AtomicBool::new(false));
        if let Some(device) = camera.device() {
            let flag = Arc::clone(&control_lost);
            device.connect_control_lost(move |_| flag.store(true, Ordering::SeqCst));
        }
        Ok(Self {
            id: id.to_owned(),
            camera,
            stream,
            control_lost,
            frame_timeout: DEFAULT_FRAME_TIMEOUT,
            acquiring: false,
        })
    }

    /// How long a grab waits for a frame before the camera counts as lost.
    pub fn set_frame_timeout(&mut self, timeout: Duration) {
        self.frame_timeout = timeout;
    }

    /// The exposure time in microseconds, as the camera reports it.
    pub fn exposure_us(&self) -> Result<f64, VisionError> {
        self.camera
            .exposure_time()
            .map_err(|e| self.failure("reading the exposure", e))
    }

    /// Sets the exposure time and returns what the camera took (it may round); a value
    /// outside the camera's range is refused with that range.
    pub fn set_exposure_us(&mut self, exposure_us: f64) -> Result<f64, VisionError> {
        self.set_within(
            "exposure (µs)",
            exposure_us,
            self.camera.exposure_time_bounds(),
            |camera, value| camera.set_exposure_time(value),
            |camera| camera.exposure_time(),
        )
    }

    /// The gain in dB, as the camera reports it.
    pub fn gain_db(&self) -> Result<f64, VisionError> {
        self.camera.gain().map_err(|e| self.failure("reading the gain", e))
    }

    /// Sets the gain and returns what the camera took; a value outside the camera's range is
    /// refused with that range.
    pub fn set_gain_db(&mut self, gain_db: f64) -> Result<f64, VisionError> {
        self.set_within(
            "gain (dB)",
            gain_db,
            self.camera.gain_bounds(),
            |camera, value| camera.set_gain(value),
            |camera| camera.gain(),
        )
    }

    fn set_within(
        &self,
        what: &str,
        value: f64,
        bounds: Result<(f64, f64), aravis::glib::Error>,
        set: impl FnOnce(&Camera, f64) -> Result<(), aravis::glib::Error>,
        get: impl FnOnce(&Camera) -> Result<f64, aravis::glib::Error>,
    ) -> Result<f64, VisionError> {
        let (low, high) = bounds.map_err(|e| self.failure(&format!("reading the {what} range"), e))?;
        if !(low..=high).contains(&value) {
            return Err(self.refuse(format!("{what} {value} is outside its range {low} to {high}")));
        }
        set(&self.camera, value).map_err(|e| self.failure(&format!("setting the {what}"), e))?;
        get(&self.camera).map_err(|e| self.failure(&format!("reading the {what} back"), e))
    }

    fn refuse(&self, problem: String) -> VisionError {
        VisionError::FrameSource {
            source_name: self.describe(),
            problem,
        }
    }

    fn failure(&self, doing: &str, error: aravis::glib::Error) -> VisionError {
        self.refuse(format!("{doing} failed: {error}"))
    }
}

impl FrameSource for GenicamCamera {
    fn describe(&self) -> String {
        format!("GenICam camera {}", self.id)
    }

    /// The next complete frame. Incomplete frames (lost packets) are dropped and waited past;
    /// no complete frame within the frame timeout, or a control channel the camera stopped
    /// answering, is an error saying the camera is lost.
    fn grab(&mut self) -> Result<Option<Mat>, VisionError> {
        if !self.acquiring {
            self.camera
                .start_acquisition()
                .map_err(|e| self.failure("starting acquisition", e))?;
            self.acquiring = true;
        }
        let deadline = Instant::now() + self.frame_timeout;
        let mut incomplete = 0_u32;
        loop {
            if self.control_lost.load(Ordering::SeqCst) {
                return Err(self.refuse("lost: the camera stopped answering its control channel".into()));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(self.refuse(format!(
                    "lost: no complete frame within {:.1} s ({incomplete} incomplete)",
                    self.frame_timeout.as_secs_f64()
                )));
            }
            let wait_us = u64::try_from(left.min(POP_SLICE).as_micros()).unwrap_or(u64::MAX);
            let Some(buffer) = self.stream.timeout_pop_buffer(wait_us) else {
                continue;
            };
            let frame = if buffer.status() == BufferStatus::Success {
                Some(buffer_to_bgr(&buffer).map_err(|problem| self.refuse(problem)))
            } else {
                incomplete += 1;
                None
            };
            self.stream.push_buffer(buffer);
            if let Some(frame) = frame {
                return frame.map(Some);
            }
        }
    }
}

impl Drop for GenicamCamera {
    fn drop(&mut self) {
        if self.acquiring {
            if let Err(error) = self.camera.stop_acquisition() {
                tracing::debug!("{}: stopping acquisition failed: {error}", self.describe());
            }
        }
    }
}

/// How a GenICam pixel format becomes BGR: its bytes per pixel, its channels, and the OpenCV
/// conversion (none for BGR itself).
fn conversion(format: PixelFormat) -> Option<(usize, i32, Option<i32>)> {
    // OpenCV names a Bayer pattern by its second row, so GenICam's RGGB is OpenCV's BG.
    Some(match format {
        PixelFormat::MONO_8 => (1, 1, Some(imgproc::COLOR_GRAY2BGR)),
        PixelFormat::MONO_16 => (2, 1, Some(imgproc::COLOR_GRAY2BGR)),
        PixelFormat::BAYER_RG_8 => (1, 1, Some(imgproc::COLOR_BayerBG2BGR)),
        PixelFormat::BAYER_BG_8 => (1, 1, Some(imgproc::COLOR_BayerRG2BGR)),
        PixelFormat::BAYER_GR_8 => (1, 1, Some(imgproc::COLOR_BayerGB2BGR)),
        PixelFormat::BAYER_GB_8 => (1, 1, Some(imgproc::COLOR_BayerGR2BGR)),
        PixelFormat::RGB_8_PACKED => (3, 3, Some(imgproc::COLOR_RGB2BGR)),
        PixelFormat::BGR_8_PACKED => (3, 3, None),
        _ => return None,
    })
}

/// A complete buffer's image as 8-bit BGR; the problem in words when its format is not one
/// Folio reads or its data is short.
fn buffer_to_bgr(buffer: &Buffer) -> Result<Mat, String> {
    let format = buffer.image_pixel_format();
    let (bytes_per_pixel, channels, code) =
        conversion(format).ok_or_else(|| format!("pixel format 0x{:08x} is not supported", format.raw()))?;
    let (width, height) = (buffer.image_width(), buffer.image_height());
    let (pad_x, _) = buffer.image_padding();
    let to_usize = |n: i32| usize::try_from(n).map_err(|_| format!("a frame of {width}×{height} (padding {pad_x})"));
    let (columns, rows, padding) = (to_usize(width)?, to_usize(height)?, to_usize(pad_x)?);
    let row_bytes = columns * bytes_per_pixel;
    let stride = row_bytes + padding;
    let data = buffer.image_data();
    if rows == 0 || columns == 0 || data.len() < stride * (rows - 1) + row_bytes {
        return Err(format!("a frame of {width}×{height} came with {} bytes", data.len()));
    }
    let packed: Vec<u8> = data
        .chunks(stride)
        .take(rows)
        .flat_map(|row| &row[..row_bytes])
        .copied()
        .collect();
    to_bgr_mat(&packed, rows, columns, bytes_per_pixel, channels, code).map_err(|e| e.to_string())
}

fn to_bgr_mat(
    packed: &[u8],
    rows: usize,
    columns: usize,
    bytes_per_pixel: usize,
    channels: i32,
    code: Option<i32>,
) -> opencv::Result<Mat> {
    let rows = i32::try_from(rows)?;
    let mut eight_bit = Mat::default();
    if bytes_per_pixel == 2 {
        // GenICam's 16-bit pixels are little-endian.
        let wide: Vec<u16> = packed
            .chunks_exact(2)
            .map(|pair| u16::from_le_bytes([pair[0], pair[1]]))
            .collect();
        let image = Mat::new_rows_cols_with_data(rows, i32::try_from(columns)?, &wide)?;
        image.convert_to(&mut eight_bit, core::CV_8U, 1.0 / 257.0, 0.0)?;
    } else {
        let flat = Mat::new_rows_cols_with_data(rows, i32::try_from(columns * bytes_per_pixel)?, packed)?;
        eight_bit = flat.reshape(channels, rows)?.try_clone()?;
    }
    let Some(code) = code else {
        return Ok(eight_bit);
    };
    let mut bgr = Mat::default();
    imgproc::cvt_color_def(&eight_bit, &mut bgr, code)?;
    Ok(bgr)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::Vec3b;

    fn convert(format: PixelFormat, packed: &[u8], rows: usize, columns: usize) -> Mat {
        let (bytes_per_pixel, channels, code) = conversion(format).unwrap();
        to_bgr_mat(packed, rows, columns, bytes_per_pixel, channels, code).unwrap()
    }

    #[test]
    fn rgb_mono16_and_bayer_pixels_become_bgr() {
        let rgb = convert(PixelFormat::RGB_8_PACKED, &[10, 20, 30, 40, 50, 60], 1, 2);
        assert_eq!(*rgb.at_2d::<Vec3b>(0, 1).unwrap(), Vec3b::from([60, 50, 40]));
        let wide = convert(PixelFormat::MONO_16, &[0xff, 0xff, 0x00, 0x80], 1, 2);
        assert_eq!(*wide.at_2d::<Vec3b>(0, 0).unwrap(), Vec3b::from([255, 255, 255]));
        assert_eq!(*wide.at_2d::<Vec3b>(0, 1).unwrap(), Vec3b::from([128, 128, 128]));
        // An RGGB mosaic of a pure red scene: red sites bright, the rest dark.
        let mut mosaic = vec![0_u8; 8 * 8];
        for row in (0..8).step_by(2) {
            for column in (0..8).step_by(2) {
                mosaic[row * 8 + column] = 200;
            }
        }
        let red = convert(PixelFormat::BAYER_RG_8, &mosaic, 8, 8);
        let pixel = red.at_2d::<Vec3b>(4, 4).unwrap();
        assert!(pixel[2] > 150 && pixel[0] < 50 && pixel[1] < 50, "{pixel:?}");
        assert!(conversion(PixelFormat::BAYER_RG_12P).is_none());
    }
}
