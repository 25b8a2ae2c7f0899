//! Pressure-sensitive tape from an old repair: a strip across the fragment whose carrier has
//! yellowed and whose adhesive has darkened, most at the strip's edges where dirt collects; the
//! film's glare washes out a band along it.

use super::super::work::Work;
use super::super::DamageError;
use super::pixels::tint;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

const AGED_ADHESIVE: [f32; 3] = [0.62, 0.82, 0.95];
const DIRTY_EDGE: [f32; 3] = [0.55, 0.62, 0.70];

pub(super) fn tape(frag: &mut Work, intensity: f32, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    let s = intensity;
    let strips = if s > 0.8 && rng.gen_bool(0.5) { 2 } else { 1 };
    for _ in 0..strips {
        strip(frag, s, rng);
    }
    Ok(())
}

fn strip(frag: &mut Work, s: f32, rng: &mut ChaCha8Rng) {
    let through = frag.random_inner_point(0.0, rng);
    let angle: f32 = rng.gen_range(0.0..std::f32::consts::PI);
    // The strip's normal, and its half width.
    let (nx, ny) = (-angle.sin(), angle.cos());
    let half = frag.size * rng.gen_range(0.06f32..0.1) * (0.7 + 0.5 * s);
    let ageing = (0.25 + 0.55 * s) * rng.gen_range(0.7f32..1.0);
    let glare_at = rng.gen_range(-0.5f32..0.5) * half;
    let glare_width = half * rng.gen_range(0.15f32..0.35);
    let glare = 0.45 * s * rng.gen_range(0.5f32..1.0);
    let edge_px = (half * 0.06).max(1.0);
    let w = frag.width as usize;
    for i in 0..frag.len() {
        if frag.alpha[i] == 0 {
            continue;
        }
        let (x, y) = ((i % w) as f32 - through.0, (i / w) as f32 - through.1);
        let across = x * nx + y * ny;
        if across.abs() > half {
            continue;
        }
        tint(&mut frag.colour, i, AGED_ADHESIVE, ageing);
        let from_edge = half - across.abs();
        tint(&mut frag.colour, i, DIRTY_EDGE, 0.5 * s * (-from_edge / edge_px).exp());
        let sheen = glare * (-((across - glare_at) / glare_width).powi(2)).exp();
        for c in 0..3 {
            let v = &mut frag.colour[i * 3 + c];
            *v += (255.0 - *v) * sheen;
        }
    }
}
