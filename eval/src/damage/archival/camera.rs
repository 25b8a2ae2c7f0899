//! The photograph of the fragment: the lens slightly out of focus, light falling off across
//! the table and towards the corners, sensor noise (shot noise growing with brightness, and a
//! floor), and the JPEG compression of a camera that saves JPEG.

use super::super::work::Work;
use super::super::DamageError;
use super::pixels::{colour_mat, filter_on_paper, store_colour};
use opencv::core::{self, Mat, Point, Scalar, Size, Vector, CV_32F, CV_8U};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

pub(super) fn camera(frag: &mut Work, intensity: f32, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    let s = intensity;
    defocus(frag, 0.5 + 2.0 * s * rng.gen_range(0.7f32..1.0))?;
    uneven_light(frag, s, rng);
    sensor_noise(frag, s, rng);
    jpeg(frag, (95.0 - 65.0 * s * rng.gen_range(0.8f32..1.0)).round() as i32)?;
    Ok(())
}

/// A disc (the lens's circle of confusion) of `radius` px, on the paper only.
fn defocus(frag: &mut Work, radius: f32) -> Result<(), DamageError> {
    let r = radius.ceil() as i32;
    let side = 2 * r + 1;
    let mut kernel = Mat::new_rows_cols_with_default(side, side, CV_32F, Scalar::all(0.0))?;
    imgproc::circle(
        &mut kernel,
        Point::new(r, r),
        radius.round().max(1.0) as i32,
        Scalar::all(1.0),
        -1,
        imgproc::LINE_AA,
        0,
    )?;
    let total = core::sum_elems(&kernel)?[0];
    let mut unit = Mat::default();
    kernel.convert_to(&mut unit, CV_32F, 1.0 / total.max(1e-6), 0.0)?;
    let image = colour_mat(frag)?;
    let blurred = filter_on_paper(frag, &image, |src, dst| {
        imgproc::filter_2d(src, dst, -1, &unit, Point::new(-1, -1), 0.0, core::BORDER_REPLICATE)
    })?;
    store_colour(frag, &blurred)?;
    Ok(())
}

/// Light that falls off along a random direction and towards the fragment's far corners.
fn uneven_light(frag: &mut Work, s: f32, rng: &mut ChaCha8Rng) {
    let angle: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
    let (dx, dy) = (angle.cos(), angle.sin());
    let slope = 0.35 * s * rng.gen_range(0.6f32..1.0);
    let vignette = 0.2 * s;
    let w = frag.width as usize;
    let half_diagonal = (frag.width as f32).hypot(frag.height as f32) / 2.0;
    let (cx, cy) = (frag.width as f32 / 2.0, frag.height as f32 / 2.0);
    for i in 0..frag.len() {
        if frag.alpha[i] == 0 {
            continue;
        }
        let (x, y) = (
            ((i % w) as f32 - cx) / half_diagonal,
            ((i / w) as f32 - cy) / half_diagonal,
        );
        let gain = (1.0 + slope * (x * dx + y * dy)) * (1.0 - vignette * (x * x + y * y));
        for c in 0..3 {
            frag.colour[i * 3 + c] *= gain;
        }
    }
}

/// Shot noise (its variance proportional to the signal) and a floor of read noise, per channel.
fn sensor_noise(frag: &mut Work, s: f32, rng: &mut ChaCha8Rng) {
    let shot = 0.35 * s;
    let floor = 1.0 + 4.0 * s;
    for i in 0..frag.len() {
        if frag.alpha[i] == 0 {
            continue;
        }
        for c in 0..3 {
            let v = &mut frag.colour[i * 3 + c];
            let sigma = (shot * shot * v.max(0.0) + floor * floor).sqrt();
            let n: f32 = rng.sample(StandardNormal);
            *v += sigma * n;
        }
    }
}

/// The colour saved as a JPEG of `quality` and read back (the surround stays black, so the
/// edge rings against it as it would against a dark table).
fn jpeg(frag: &mut Work, quality: i32) -> Result<(), DamageError> {
    let image = colour_mat(frag)?;
    let mut bytes8 = Mat::default();
    image.convert_to(&mut bytes8, CV_8U, 1.0, 0.0)?;
    let mut encoded = Vector::<u8>::new();
    let parameters = Vector::<i32>::from_iter([imgcodecs::IMWRITE_JPEG_QUALITY, quality.clamp(5, 100)]);
    imgcodecs::imencode(".jpg", &bytes8, &mut encoded, &parameters)?;
    let decoded = imgcodecs::imdecode(&encoded, imgcodecs::IMREAD_COLOR)?;
    if decoded.size()? != Size::new(frag.width, frag.height) {
        return Err(DamageError::OpenCv(opencv::Error::new(
            core::StsError,
            "JPEG round trip changed the image size".to_string(),
        )));
    }
    let mut back = Mat::default();
    decoded.convert_to(&mut back, CV_32F, 1.0, 0.0)?;
    store_colour(frag, &back)?;
    Ok(())
}
