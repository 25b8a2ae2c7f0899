//! Ageing: the paper yellows as a whole and in patches, foxing spots (a rust-brown core in a
//! paler halo) appear in scattered groups, and mould grows in colonies of dark specks with a
//! greyish bloom.

use super::super::work::{unit_std_noise, Work};
use super::super::DamageError;
use super::pixels::tint;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const YELLOWED: [f32; 3] = [0.72, 0.88, 0.97];
const PATCH_BROWN: [f32; 3] = [0.70, 0.80, 0.90];
const FOX_CORE: [f32; 3] = [0.38, 0.55, 0.78];
const FOX_HALO: [f32; 3] = [0.80, 0.88, 0.95];
const MOULD_DARK: [f32; 3] = [0.30, 0.33, 0.30];
const MOULD_BLOOM: [f32; 3] = [0.86, 0.90, 0.86];

pub(super) fn ageing(frag: &mut Work, intensity: f32, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    let s = intensity;
    yellowing(frag, s, rng)?;
    foxing(frag, s, rng)?;
    let colonies = (3.0 * s * rng.gen_range(0.3f32..1.0)).round() as usize;
    for _ in 0..colonies {
        mould(frag, s, rng);
    }
    Ok(())
}

/// An overall yellowing with patches of darker discolouration.
fn yellowing(frag: &mut Work, s: f32, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    let size = frag.size.max(8.0);
    let patches = unit_std_noise(frag.width, frag.height, size * 0.3, 3, rng)?;
    let overall = 0.45 * s * rng.gen_range(0.7f32..1.0);
    for (i, p) in patches.iter().enumerate() {
        if frag.alpha[i] != 0 {
            tint(&mut frag.colour, i, YELLOWED, overall);
            tint(&mut frag.colour, i, PATCH_BROWN, 0.3 * s * (p - 0.6).max(0.0));
        }
    }
    Ok(())
}

/// Foxing spots in a few loose groups; sizes are log-normal, outlines a little irregular.
fn foxing(frag: &mut Work, s: f32, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    let spots = (s * frag.area as f32 / 1500.0 * rng.gen_range(0.6f32..1.4)).round() as usize;
    let groups: Vec<(f32, f32)> = (0..rng.gen_range(2..6))
        .map(|_| frag.random_inner_point(0.0, rng))
        .collect();
    let typical_radius = 0.6 * (1.0 + frag.size / 600.0);
    for _ in 0..spots {
        let group = groups[rng.gen_range(0..groups.len())];
        let spread = frag.size * rng.gen_range(0.05f32..0.3);
        let centre = (
            group.0 + spread * rng.gen_range(-1.0f32..1.0),
            group.1 + spread * rng.gen_range(-1.0f32..1.0),
        );
        let spread_of_sizes: f32 = rng.sample(StandardNormal);
        let core = (typical_radius * (0.6 * spread_of_sizes).exp()).clamp(0.5, 12.0);
        let halo = core * rng.gen_range(2.0f32..3.5);
        let strength = (0.4 + 0.5 * s) * rng.gen_range(0.5f32..1.0);
        let wobble: [f32; 3] = [
            rng.gen_range(0.0..1.0),
            rng.gen_range(0.0..1.0),
            rng.gen_range(0.0..6.3),
        ];
        paint_disc(frag, centre, halo, |r, angle| {
            let edge = 1.0 + 0.25 * wobble[0] * (3.0 * angle + wobble[2]).sin();
            let rc = r / (core * edge);
            let rh = r / halo;
            let core_amount = strength * (-(rc * rc) * 1.4).exp();
            let halo_amount = 0.35 * strength * (1.0 - rh).max(0.0);
            [(FOX_HALO, halo_amount), (FOX_CORE, core_amount)]
        });
    }
    Ok(())
}

/// One mould colony: a faint bloom and many specks, densest at its heart.
fn mould(frag: &mut Work, s: f32, rng: &mut ChaCha8Rng) {
    let centre = frag.random_inner_point(0.0, rng);
    let reach = frag.size * rng.gen_range(0.04f32..0.12) * (0.6 + 0.6 * s);
    let bloom = 0.35 * s;
    paint_disc(frag, centre, reach * 1.3, |r, _| {
        [(MOULD_BLOOM, bloom * (1.0 - r / (reach * 1.3)).max(0.0)), NO_LAYER]
    });
    let specks = (reach * reach * 0.08 * s).round() as usize + 5;
    for _ in 0..specks {
        let r = reach * rng.gen_range(0.0f32..1.0).powf(1.6);
        let a: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
        let at = (centre.0 + r * a.cos(), centre.1 + r * a.sin());
        let size = rng.gen_range(0.4f32..1.6);
        let dark = (0.5 + 0.4 * s) * rng.gen_range(0.5f32..1.0);
        paint_disc(frag, at, size * 2.0, |d, _| {
            [(MOULD_DARK, dark * (-(d / size).powi(2)).exp()), NO_LAYER]
        });
    }
}

/// A layer that tints nothing.
const NO_LAYER: ([f32; 3], f32) = ([1.0; 3], 0.0);

/// Tints the paper within `reach` of `centre` by the two (tint, amount) layers that `layers`
/// gives for each pixel's distance and angle from the centre, first layer first.
fn paint_disc(frag: &mut Work, centre: (f32, f32), reach: f32, layers: impl Fn(f32, f32) -> [([f32; 3], f32); 2]) {
    let w = frag.width as usize;
    let extent = reach.ceil() as i32 + 1;
    let (cx, cy) = (centre.0.round() as i32, centre.1.round() as i32);
    for y in (cy - extent).max(0)..(cy + extent + 1).min(frag.height) {
        for x in (cx - extent).max(0)..(cx + extent + 1).min(frag.width) {
            let i = y as usize * w + x as usize;
            if frag.alpha[i] == 0 {
                continue;
            }
            let (dx, dy) = (x as f32 - centre.0, y as f32 - centre.1);
            let r = (dx * dx + dy * dy).sqrt();
            if r > reach {
                continue;
            }
            for (colour, amount) in layers(r, dy.atan2(dx)) {
                if amount > 0.002 {
                    tint(&mut frag.colour, i, colour, amount);
                }
            }
        }
    }
}
