//! Paper loss: pieces gone from the edge (bitten away by handling or pests) and insect holes,
//! some of them tracks bored through the sheet. Lost paper turns transparent; the paper round
//! a loss is a little darker, as frayed fibres are. At most a third of the fragment is lost.

use super::super::work::{unit_std_noise, Work};
use super::super::DamageError;
use super::pixels::tint;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The most of the fragment's area that losses may take.
const MOST_LOST: f32 = 1.0 / 3.0;
const FRAYED: [f32; 3] = [0.78, 0.84, 0.90];

pub(super) fn loss(frag: &mut Work, intensity: f32, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    let s = intensity;
    let start_area = frag.area;
    let budget = (start_area as f32 * MOST_LOST) as usize;
    let mut lost = vec![false; frag.len()];
    let edge_losses = 1 + (2.0 * s * rng.gen_range(0.5f32..1.3)).round() as usize;
    let outline = unit_std_noise(frag.width, frag.height, (frag.size * 0.04).max(2.0), 3, rng)?;
    for _ in 0..edge_losses {
        let Some(at) = edge_point(frag, rng) else { break };
        let radius = frag.size * rng.gen_range(0.07f32..0.16) * (0.5 + s);
        mark_disc(frag, &mut lost, at, radius, Some(&outline));
    }
    let holes = (8.0 * s * rng.gen_range(0.4f32..1.2)).round() as usize;
    for _ in 0..holes {
        let mut at = frag.random_inner_point(0.0, rng);
        let radius = rng.gen_range(1.5f32..4.0) * (1.0 + frag.size / 800.0);
        // A third of the holes are tracks: a short wandering chain of holes.
        let steps = if rng.gen_bool(0.33) { rng.gen_range(6..30) } else { 1 };
        let mut heading: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
        for _ in 0..steps {
            mark_disc(frag, &mut lost, at, radius, None);
            heading += rng.gen_range(-0.5f32..0.5);
            at = (at.0 + radius * heading.cos(), at.1 + radius * heading.sin());
        }
    }
    let lost_count = lost.iter().zip(&frag.alpha).filter(|(&l, &a)| l && a != 0).count();
    if lost_count > budget {
        return Ok(()); // a loss that would leave too little is not made
    }
    let w = frag.width as usize;
    for (i, &is_lost) in lost.iter().enumerate() {
        if is_lost && frag.alpha[i] != 0 {
            frag.alpha[i] = 0;
            frag.colour[i * 3..i * 3 + 3].fill(0.0);
            frag.area -= 1;
        }
    }
    // Frayed fibres: the paper next to a loss darkens.
    for i in 0..frag.len() {
        if frag.alpha[i] == 0 {
            continue;
        }
        let (x, y) = (i % w, i / w);
        let near_loss = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)].iter().any(|&(dx, dy)| {
            let (nx, ny) = (x as i64 + dx, y as i64 + dy);
            nx >= 0
                && ny >= 0
                && (nx as usize) < w
                && (ny as usize) < frag.height as usize
                && lost[ny as usize * w + nx as usize]
        });
        if near_loss {
            tint(&mut frag.colour, i, FRAYED, 0.6);
        }
    }
    Ok(())
}

/// A random paper pixel on the fragment's outline.
fn edge_point(frag: &Work, rng: &mut ChaCha8Rng) -> Option<(f32, f32)> {
    let w = frag.width as usize;
    let h = frag.height as usize;
    for _ in 0..5000 {
        let i = rng.gen_range(0..frag.len());
        if frag.alpha[i] == 0 {
            continue;
        }
        let (x, y) = (i % w, i / w);
        let on_edge = x == 0
            || y == 0
            || x + 1 == w
            || y + 1 == h
            || frag.alpha[i - 1] == 0
            || frag.alpha[i + 1] == 0
            || frag.alpha[i - w] == 0
            || frag.alpha[i + w] == 0;
        if on_edge {
            return Some((x as f32, y as f32));
        }
    }
    None
}

/// Marks the pixels within `radius` of `centre` as lost; with `outline`, the radius is made
/// ragged by that noise field.
fn mark_disc(frag: &Work, lost: &mut [bool], centre: (f32, f32), radius: f32, outline: Option<&[f32]>) {
    let w = frag.width as usize;
    let reach = (radius * 1.6).ceil() as i32 + 1;
    let (cx, cy) = (centre.0.round() as i32, centre.1.round() as i32);
    for y in (cy - reach).max(0)..(cy + reach + 1).min(frag.height) {
        for x in (cx - reach).max(0)..(cx + reach + 1).min(frag.width) {
            let i = y as usize * w + x as usize;
            let r = ((x as f32 - centre.0).powi(2) + (y as f32 - centre.1).powi(2)).sqrt();
            let limit = radius * (1.0 + outline.map_or(0.0, |o| 0.25 * o[i]));
            if r <= limit {
                lost[i] = true;
            }
        }
    }
}
