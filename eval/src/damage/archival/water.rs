//! Water stains: the sheet wetted from one side, once or several times. Each wetting covers a
//! large, irregular part of the fragment; dirt carried by the water darkens its drying front
//! into a tide line, fainter fronts lie inside it from earlier dryings, and the ink under the
//! water ran a little.

use super::super::work::{distance, unit_std_noise, Work};
use super::super::DamageError;
use super::pixels::{blur_on_paper, colour_mat, tint};
use folio_core::stats::quantile_of_sorted;
use opencv::prelude::*;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The tide line's brown, as a multiplier per BGR channel.
const TIDE_BROWN: [f32; 3] = [0.52, 0.68, 0.84];
/// The stained paper's faint brown.
const WET_BROWN: [f32; 3] = [0.68, 0.80, 0.92];

pub(super) fn water(frag: &mut Work, intensity: f32, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    let s = intensity;
    let wettings = 1 + (2.0 * s * rng.gen_range(0.5f32..1.2)).round() as usize;
    for _ in 0..wettings {
        let wet = wetted_region(frag, s, rng)?;
        if wet.iter().all(|&w| w == 0) {
            continue;
        }
        run_the_ink(frag, &wet, 0.6 * s)?;
        stain_region(frag, &wet, s, rng)?;
    }
    Ok(())
}

/// A region entering from a random side: a noise field plus a ramp across the fragment,
/// thresholded so that a share of 25-65 % of the paper (more at higher intensity) is wet.
fn wetted_region(frag: &Work, s: f32, rng: &mut ChaCha8Rng) -> Result<Vec<u8>, DamageError> {
    let (w, h) = (frag.width, frag.height);
    let size = frag.size.max(8.0);
    let field = unit_std_noise(w, h, size * rng.gen_range(0.35f32..0.7), 4, rng)?;
    let angle: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
    let (dx, dy) = (angle.cos(), angle.sin());
    let ramp_gain = rng.gen_range(1.0f32..2.2) / size;
    let score: Vec<f32> = (0..frag.len())
        .map(|i| {
            let x = (i % w as usize) as f32 - frag.centroid.0;
            let y = (i / w as usize) as f32 - frag.centroid.1;
            0.55 * field[i] + (x * dx + y * dy) * ramp_gain * 2.0
        })
        .collect();
    let mut on_paper: Vec<f64> = (0..frag.len())
        .filter(|&i| frag.alpha[i] != 0)
        .map(|i| f64::from(score[i]))
        .collect();
    on_paper.sort_by(f64::total_cmp);
    let share = (0.25 + 0.4 * s) * rng.gen_range(0.7f32..1.0);
    let Some(threshold) = quantile_of_sorted(&on_paper, f64::from(1.0 - share)) else {
        return Ok(vec![0; frag.len()]);
    };
    Ok(score
        .iter()
        .zip(&frag.alpha)
        .map(|(&v, &a)| if a != 0 && f64::from(v) > threshold { 255 } else { 0 })
        .collect())
}

/// Blends the wet part towards a blurred copy: ink that bled while the paper was wet.
fn run_the_ink(frag: &mut Work, wet: &[u8], amount: f32) -> Result<(), DamageError> {
    let image = colour_mat(frag)?;
    let bled = blur_on_paper(frag, &image, 1.2)?;
    let mut mixed = frag.colour.clone();
    let bled = bled.data_typed::<opencv::core::Vec3f>()?;
    for (i, &w) in wet.iter().enumerate() {
        if w != 0 {
            for c in 0..3 {
                mixed[i * 3 + c] = (1.0 - amount) * mixed[i * 3 + c] + amount * bled[i][c];
            }
        }
    }
    frag.colour = mixed;
    Ok(())
}

/// The wet region's tint, darkest towards its drying front, the tide line along that front
/// and fainter earlier fronts inside.
fn stain_region(frag: &mut Work, wet: &[u8], s: f32, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    // Distance inside the wet region to its front (dry paper or the fragment's edge count the
    // same here; the front along the edge is no tide line, so that part is masked below).
    let inside = distance(wet, frag.width, frag.height)?;
    let dry: Vec<u8> = wet
        .iter()
        .zip(&frag.alpha)
        .map(|(&w, &a)| if a != 0 && w == 0 { 0 } else { 255 })
        .collect();
    let to_dry = distance(&dry, frag.width, frag.height)?;
    let line_px = rng.gen_range(1.5f32..3.5) * (1.0 + frag.size / 800.0);
    let line_strength = (0.35 + 0.45 * s) * rng.gen_range(0.7f32..1.0);
    let fronts: Vec<f32> = (0..rng.gen_range(1..4))
        .map(|k| (k as f32) * rng.gen_range(6.0f32..14.0) * line_px)
        .collect();
    let depth_scale = frag.size * 0.25;
    for i in 0..frag.len() {
        if wet[i] == 0 {
            continue;
        }
        let d = inside[i];
        // How close the pixel's front is to dry paper: a front along the fragment's own edge
        // (no dry paper near) draws no line.
        let near_dry = (-(to_dry[i] - d).max(0.0) / (3.0 * line_px)).exp();
        let mut line = 0.0f32;
        for (k, &front) in fronts.iter().enumerate() {
            let weight = if k == 0 { 1.0 } else { 0.45 / k as f32 };
            line += weight * (-((d - front) / line_px).powi(2)).exp();
        }
        let body = 0.2 + 0.3 * s * (-(d / depth_scale)).exp();
        tint(&mut frag.colour, i, WET_BROWN, body);
        tint(
            &mut frag.colour,
            i,
            TIDE_BROWN,
            (line_strength * line * near_dry).min(0.9),
        );
    }
    Ok(())
}
