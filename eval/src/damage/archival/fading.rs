//! Faded and bleached ink: the ink's depth below the local paper tone shrinks unevenly across
//! the sheet (light reached it unevenly), and black iron-gall ink turns brown as it fades, so
//! it loses more blue and green than red.

use super::super::work::{unit_std_noise, Work};
use super::super::DamageError;
use super::pixels::{colour_mat, filter_on_paper};
use opencv::core::{self, Mat, Point, Size};
use opencv::imgproc;
use opencv::prelude::*;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// How much of the ink's depth each BGR channel keeps relative to the others as it browns.
const BROWNING: [f32; 3] = [1.0, 0.9, 0.7];

pub(super) fn fading(frag: &mut Work, intensity: f32, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    let s = intensity;
    let paper = paper_tone(frag)?;
    let paper = paper.data_typed::<core::Vec3f>()?;
    let size = frag.size.max(8.0);
    let unevenness = unit_std_noise(frag.width, frag.height, size * rng.gen_range(0.3f32..0.6), 3, rng)?;
    let mean_kept = 1.0 - 0.75 * s * rng.gen_range(0.8f32..1.0);
    let browning = s * rng.gen_range(0.5f32..1.0);
    for i in 0..frag.len() {
        if frag.alpha[i] == 0 {
            continue;
        }
        let kept = (mean_kept * (1.0 + 0.3 * unevenness[i])).clamp(0.08, 1.0);
        for c in 0..3 {
            let local_paper = paper[i][c].max(frag.colour[i * 3 + c]);
            let depth = local_paper - frag.colour[i * 3 + c];
            let channel_kept = kept * (1.0 - browning + browning * BROWNING[c]);
            frag.colour[i * 3 + c] = local_paper - depth * channel_kept;
        }
    }
    Ok(())
}

/// The paper's tone around each pixel: the brightest colour within a few stroke widths
/// (ink is darker than paper), smoothed.
fn paper_tone(frag: &Work) -> Result<Mat, DamageError> {
    let image = colour_mat(frag)?;
    let radius = (frag.size / 60.0).clamp(3.0, 12.0).round() as i32;
    let kernel = imgproc::get_structuring_element(
        imgproc::MORPH_ELLIPSE,
        Size::new(2 * radius + 1, 2 * radius + 1),
        Point::new(-1, -1),
    )?;
    let mut brightest = Mat::default();
    imgproc::dilate(
        &image,
        &mut brightest,
        &kernel,
        Point::new(-1, -1),
        1,
        core::BORDER_REPLICATE,
        imgproc::morphology_default_border_value()?,
    )?;
    let sigma = f64::from(radius);
    Ok(filter_on_paper(frag, &brightest, |src, dst| {
        imgproc::gaussian_blur(src, dst, Size::new(0, 0), sigma, sigma, core::BORDER_REPLICATE)
    })?)
}
