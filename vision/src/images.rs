//! Reading the two kinds of input image: the template (the intact page) and a fragment
//! (an RGBA cut-out whose alpha is its mask, or an RGB image with a separate mask file).
//! Validation happens here, once, so that matchers can assume a usable mask.

use crate::VisionError;
use folio_core::image_limits::{read_image_file, ImageLimitError};
use opencv::core::{self, Mat, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use sha2::{Digest, Sha256};
use std::path::Path;

/// The intact reference page that fragments are located in.
pub struct Template {
    /// A name for messages: the file path, or a label for in-memory templates.
    pub name: String,
    /// 8-bit single-channel image.
    pub gray: Mat,
    /// SHA-256 (hex) of the source file, or of the pixels for in-memory templates; the cache key.
    pub content_key: String,
}

impl Template {
    /// Reads a template image file (any format OpenCV decodes; colour is converted to gray).
    pub fn load(path: &Path) -> Result<Self, VisionError> {
        let bytes = read_file(path)?;
        let image = decode(path, &bytes)?;
        Self {
            name: path.display().to_string(),
            gray: to_gray(&image)?,
            content_key: hex_digest(&bytes),
        }
        .checked()
    }

    /// Wraps an in-memory BGR or gray image; the key hashes its pixels.
    pub fn from_image(name: &str, image: &Mat) -> Result<Self, VisionError> {
        let gray = to_gray(image)?;
        let content_key = hex_digest(gray.data_bytes()?);
        Self {
            name: name.to_string(),
            gray,
            content_key,
        }
        .checked()
    }

    /// The template, unless it is too small to hold a page ([`MIN_TEMPLATE_SIDE_PX`]): in a
    /// handful of pixels every placement of a fragment looks alike.
    fn checked(self) -> Result<Self, VisionError> {
        let (width, height) = self.size();
        if width.min(height) < MIN_TEMPLATE_SIDE_PX {
            return Err(VisionError::TemplateTooSmall {
                name: self.name,
                width,
                height,
                min: MIN_TEMPLATE_SIDE_PX,
            });
        }
        Ok(self)
    }

    /// Width and height in pixels.
    pub fn size(&self) -> (i32, i32) {
        (self.gray.cols(), self.gray.rows())
    }
}

/// A fragment to locate: its gray pixels and its mask (255 inside, 0 outside).
#[derive(Clone)]
pub struct FragmentImage {
    /// A name for messages: the file path, or a label.
    pub name: String,
    /// 8-bit single-channel image; pixels outside the mask carry no meaning.
    pub gray: Mat,
    /// 8-bit single-channel mask, 255 on the fragment.
    pub mask: Mat,
}

/// The shortest side of a template, pixels.
pub const MIN_TEMPLATE_SIDE_PX: i32 = 64;

/// Fewer fragment pixels than this (an 8 × 8 square) cannot be located: refused before any
/// method spends time on them.
pub const MIN_MASK_PIXELS: i32 = 64;

/// A fragment must hold a pixel at least this far from its background (a 5 × 5 square does):
/// a one-pixel line or a sliver has no interior to match, however long it is.
pub const MIN_INSCRIBED_RADIUS_PX: f32 = 3.0;

impl FragmentImage {
    /// Reads a fragment: an RGBA image whose alpha is the mask, or, with `mask_path`, any image
    /// plus a separate mask image (nonzero = fragment).
    pub fn load(path: &Path, mask_path: Option<&Path>) -> Result<Self, VisionError> {
        let name = path.display().to_string();
        let image = decode(path, &read_file(path)?)?;
        let mask = match mask_path {
            Some(mask_path) => {
                let mask_image = decode(mask_path, &read_file(mask_path)?)?;
                // An RGBA mask says where the fragment is in its alpha, as a cut-out does.
                let mask = match mask_image.channels() {
                    4 => alpha_mask(&mask_image)?,
                    _ => binarise(&to_gray(&mask_image)?)?,
                };
                if mask.size()? != image.size()? {
                    return Err(VisionError::BadMask {
                        name,
                        problem: format!(
                            "the mask {} is {}x{} px but the image is {}x{} px",
                            mask_path.display(),
                            mask.cols(),
                            mask.rows(),
                            image.cols(),
                            image.rows()
                        ),
                    });
                }
                mask
            }
            None if image.channels() == 4 => alpha_mask(&image)?,
            None => {
                return Err(VisionError::BadMask {
                    name,
                    problem: "the image has no alpha channel; give an RGBA cut-out or a separate --mask".into(),
                })
            }
        };
        Self::new(name, to_gray(&image)?, mask)
    }

    /// Wraps an in-memory BGRA cut-out (alpha = mask).
    pub fn from_bgra(name: &str, bgra: &Mat) -> Result<Self, VisionError> {
        Self::new(name.to_string(), to_gray(bgra)?, alpha_mask(bgra)?)
    }

    /// Checks the mask and builds the fragment.
    fn new(name: String, gray: Mat, mask: Mat) -> Result<Self, VisionError> {
        let inside = core::count_non_zero(&mask)?;
        let total = mask.rows() * mask.cols();
        if inside == 0 {
            return Err(VisionError::BadMask {
                name,
                problem: "the mask is empty (0 fragment pixels): nothing to locate".into(),
            });
        }
        if inside < MIN_MASK_PIXELS {
            return Err(VisionError::BadMask {
                name,
                problem: format!(
                    "the fragment has {inside} pixels; at least {MIN_MASK_PIXELS} are needed to locate it"
                ),
            });
        }
        if inside == total {
            return Err(VisionError::BadMask {
                name,
                problem: "the mask is fully opaque: the fragment is not cut out from its background".into(),
            });
        }
        let radius = inscribed_radius(&mask)?;
        if radius < MIN_INSCRIBED_RADIUS_PX {
            return Err(VisionError::BadMask {
                name,
                problem: format!(
                    "the fragment is nowhere {:.0} px wide (at its widest about {:.0} px wide): too thin to locate",
                    2.0 * MIN_INSCRIBED_RADIUS_PX - 1.0,
                    2.0 * radius - 1.0
                ),
            });
        }
        Ok(Self { name, gray, mask })
    }

    /// Number of fragment pixels.
    pub fn area_px(&self) -> Result<i32, VisionError> {
        Ok(core::count_non_zero(&self.mask)?)
    }

    /// The gray image with the background set to the fragment's mean gray, so that the cut
    /// outline does not show as a strong edge.
    pub fn filled_background(&self) -> Result<Mat, VisionError> {
        let mean = core::mean(&self.gray, &self.mask)?;
        let mut background = Mat::default();
        core::bitwise_not_def(&self.mask, &mut background)?;
        let mut filled = self.gray.try_clone()?;
        filled.set_to(&mean, &background)?;
        Ok(filled)
    }
}

/// The largest distance, pixels, from a fragment pixel of `mask` to the background (or the
/// image border, beyond which there is no fragment either).
fn inscribed_radius(mask: &Mat) -> Result<f32, VisionError> {
    let mut padded = Mat::default();
    core::copy_make_border(
        mask,
        &mut padded,
        1,
        1,
        1,
        1,
        core::BORDER_CONSTANT,
        core::Scalar::all(0.0),
    )?;
    let mut distance = Mat::default();
    imgproc::distance_transform(
        &padded,
        &mut distance,
        imgproc::DIST_L2,
        imgproc::DIST_MASK_PRECISE,
        core::CV_32F,
    )?;
    let mut max = 0.0;
    core::min_max_loc(&distance, None, Some(&mut max), None, None, &core::no_array())?;
    Ok(max as f32)
}

/// Reads a colour image file (a camera frame) as 8-bit BGR; gray and BGRA files are converted.
/// Errors name the file: unreadable, or not a decodable image.
pub fn read_bgr(path: &Path) -> Result<Mat, VisionError> {
    let image = decode(path, &read_file(path)?)?;
    let code = match image.channels() {
        3 => return Ok(image),
        1 => imgproc::COLOR_GRAY2BGR,
        4 => imgproc::COLOR_BGRA2BGR,
        n => {
            return Err(VisionError::OpenCv(opencv::Error::new(
                core::StsBadArg,
                format!("{}: images with {n} channels are not supported", path.display()),
            )))
        }
    };
    let mut bgr = Mat::default();
    imgproc::cvt_color_def(&image, &mut bgr, code)?;
    Ok(bgr)
}

/// Reads an image file within the limits of `folio_core::image_limits`, checked from its
/// header before anything is decoded.
fn read_file(path: &Path) -> Result<Vec<u8>, VisionError> {
    read_image_file(path).map_err(|error| match error {
        ImageLimitError::Read { path, source } => VisionError::Read { path, source },
        ImageLimitError::NoSize { path } => VisionError::Decode { path },
        other => VisionError::TooLarge(other),
    })
}

/// Decodes image bytes to 8-bit, keeping alpha; 16-bit images are scaled down.
fn decode(path: &Path, bytes: &[u8]) -> Result<Mat, VisionError> {
    let undecodable = || VisionError::Decode {
        path: path.to_path_buf(),
    };
    if bytes.is_empty() {
        return Err(undecodable());
    }
    let buffer = Vector::<u8>::from_slice(bytes);
    // OpenCV reports some corrupt files as an exception and others as an empty Mat.
    let image = imgcodecs::imdecode(&buffer, imgcodecs::IMREAD_UNCHANGED).map_err(|_| undecodable())?;
    if image.empty() {
        return Err(undecodable());
    }
    if image.depth() == core::CV_8U {
        return Ok(image);
    }
    let mut eight_bit = Mat::default();
    let scale = if image.depth() == core::CV_16U {
        1.0 / 257.0
    } else {
        255.0
    };
    image.convert_to(&mut eight_bit, core::CV_8U, scale, 0.0)?;
    Ok(eight_bit)
}

/// Gray version of a 1-, 3- or 4-channel 8-bit image.
pub fn to_gray(image: &Mat) -> Result<Mat, VisionError> {
    let code = match image.channels() {
        1 => return Ok(image.try_clone()?),
        3 => imgproc::COLOR_BGR2GRAY,
        4 => imgproc::COLOR_BGRA2GRAY,
        n => {
            return Err(VisionError::OpenCv(opencv::Error::new(
                core::StsBadArg,
                format!("images with {n} channels are not supported"),
            )))
        }
    };
    let mut gray = Mat::default();
    imgproc::cvt_color_def(image, &mut gray, code)?;
    Ok(gray)
}

/// The alpha channel of a BGRA image, binarised (alpha > 127 is fragment).
fn alpha_mask(bgra: &Mat) -> Result<Mat, VisionError> {
    let mut alpha = Mat::default();
    core::extract_channel(bgra, &mut alpha, 3)?;
    binarise(&alpha)
}

fn binarise(gray: &Mat) -> Result<Mat, VisionError> {
    let mut mask = Mat::default();
    imgproc::threshold(gray, &mut mask, 127.0, 255.0, imgproc::THRESH_BINARY)?;
    Ok(mask)
}

fn hex_digest(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
        let path = dir.join(name);
        let mut file = std::fs::File::create(&path).expect("create");
        file.write_all(bytes).expect("write");
        path
    }

    fn png(image: &Mat) -> Vec<u8> {
        let mut buffer = Vector::<u8>::new();
        imgcodecs::imencode_def(".png", image, &mut buffer).expect("encode");
        buffer.to_vec()
    }

    fn bgra_with_alpha(alpha: u8, square: Option<i32>) -> Mat {
        let mut image =
            Mat::new_rows_cols_with_default(40, 40, core::CV_8UC4, core::Scalar::new(90.0, 90.0, 90.0, alpha as f64))
                .expect("mat");
        if let Some(side) = square {
            imgproc::rectangle(
                &mut image,
                core::Rect::new(5, 5, side, side),
                core::Scalar::new(90.0, 90.0, 90.0, 255.0),
                -1,
                imgproc::LINE_8,
                0,
            )
            .expect("fill");
        }
        image
    }

    #[test]
    fn corrupt_file_names_the_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = write(dir.path(), "broken.png", b"\x89PNG\r\n\x1a\nthis is not a png");
        let message = FragmentImage::load(&path, None).err().expect("must fail").to_string();
        assert!(
            message.contains("broken.png") && message.contains("not a readable image"),
            "{message}"
        );
    }

    #[test]
    fn a_template_too_small_to_hold_a_page_is_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let stamp = Mat::new_rows_cols_with_default(16, 16, core::CV_8UC1, core::Scalar::all(128.0)).expect("mat");
        let path = write(dir.path(), "stamp.png", &png(&stamp));
        let message = Template::load(&path).err().expect("must fail").to_string();
        assert!(message.contains("stamp.png") && message.contains("16x16"), "{message}");
    }

    #[test]
    fn missing_file_is_a_read_error() {
        let message = Template::load(Path::new("/nonexistent/page.png"))
            .err()
            .expect("must fail")
            .to_string();
        assert!(
            message.contains("/nonexistent/page.png") && message.contains("cannot read"),
            "{message}"
        );
    }

    #[test]
    fn empty_and_opaque_masks_are_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let empty = write(dir.path(), "empty.png", &png(&bgra_with_alpha(0, None)));
        let opaque = write(dir.path(), "opaque.png", &png(&bgra_with_alpha(255, None)));
        let empty_message = FragmentImage::load(&empty, None).err().expect("empty").to_string();
        assert!(empty_message.contains("mask is empty"), "{empty_message}");
        let opaque_message = FragmentImage::load(&opaque, None).err().expect("opaque").to_string();
        assert!(opaque_message.contains("fully opaque"), "{opaque_message}");
    }

    #[test]
    fn fragments_too_small_or_thin_to_locate_are_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let tiny = write(dir.path(), "tiny.png", &png(&bgra_with_alpha(0, Some(4))));
        let message = FragmentImage::load(&tiny, None).err().expect("tiny").to_string();
        assert!(
            message.contains("tiny.png") && message.contains("16 pixels"),
            "{message}"
        );
        let mut line = Mat::new_rows_cols_with_default(40, 120, core::CV_8UC4, core::Scalar::all(0.0)).expect("mat");
        imgproc::line(
            &mut line,
            core::Point::new(2, 20),
            core::Point::new(117, 20),
            core::Scalar::new(90.0, 90.0, 90.0, 255.0),
            1,
            imgproc::LINE_8,
            0,
        )
        .expect("draw");
        let thin = write(dir.path(), "line.png", &png(&line));
        let message = FragmentImage::load(&thin, None).err().expect("line").to_string();
        assert!(message.contains("about 1 px wide"), "{message}");
        // A 9 × 9 square is small but has an inside: it is located (or not) by the methods.
        let small = write(dir.path(), "small.png", &png(&bgra_with_alpha(0, Some(9))));
        assert!(FragmentImage::load(&small, None).is_ok());
    }

    #[test]
    fn an_rgba_mask_is_read_from_its_alpha() {
        let dir = tempfile::tempdir().expect("tempdir");
        let rgb = Mat::new_rows_cols_with_default(40, 40, core::CV_8UC3, core::Scalar::all(128.0)).expect("mat");
        let image = write(dir.path(), "rgb.png", &png(&rgb));
        // White everywhere, so its grey levels would say "all fragment"; its alpha says a square.
        let mut mask =
            Mat::new_rows_cols_with_default(40, 40, core::CV_8UC4, core::Scalar::new(255.0, 255.0, 255.0, 0.0))
                .expect("mat");
        imgproc::rectangle(
            &mut mask,
            core::Rect::new(5, 5, 20, 20),
            core::Scalar::all(255.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .expect("fill");
        let mask = write(dir.path(), "mask.png", &png(&mask));
        let fragment = FragmentImage::load(&image, Some(&mask)).expect("load");
        assert_eq!(fragment.area_px().expect("area"), 400);
    }

    #[test]
    fn alpha_becomes_the_mask() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = write(dir.path(), "good.png", &png(&bgra_with_alpha(0, Some(20))));
        let fragment = FragmentImage::load(&path, None).expect("load");
        assert_eq!(fragment.area_px().expect("area"), 400);
    }

    #[test]
    fn rgb_without_mask_asks_for_one() {
        let dir = tempfile::tempdir().expect("tempdir");
        let rgb = Mat::new_rows_cols_with_default(20, 20, core::CV_8UC3, core::Scalar::all(128.0)).expect("mat");
        let path = write(dir.path(), "rgb.png", &png(&rgb));
        let message = FragmentImage::load(&path, None).err().expect("must fail").to_string();
        assert!(message.contains("--mask"), "{message}");
    }
}
