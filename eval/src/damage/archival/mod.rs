//! The archival damage family: damage as conservators meet it on real archive material, built
//! independently of the classic filters (burn, stain, crumple) that the methods were tuned on,
//! so that a benchmark can tune on one family and report on the other.
//!
//! - `water`: water stains over large parts of the sheet, entering from one side, with tide
//!   lines at the drying fronts and ink that ran while wet.
//! - `ageing`: yellowing, patchy discolouration, foxing spots with halos and mould colonies.
//! - `fading`: ink bleached unevenly towards the paper, iron-gall black turning brown.
//! - `loss`: paper lost at the edge and insect holes and tracks (the mask loses them too).
//! - `tape`: a yellowed strip of pressure-sensitive tape with glare and dirty edges.
//! - `camera`: the photograph itself: slightly out of focus, unevenly lit, sensor noise and
//!   JPEG compression.
//!
//! Each filter takes an intensity in [0, 1] and its own random stream.

mod ageing;
mod camera;
mod fading;
mod loss;
mod pixels;
mod tape;
mod water;

use super::work::Work;
use super::{Damage, DamageError};
use rand_chacha::ChaCha8Rng;

/// Applies the archival components of `damage` in the order the sheet would have met them:
/// ageing, fading, water, loss, tape, then the camera. `stream(k)` gives each filter its own
/// random stream.
pub(super) fn archival(
    frag: &mut Work,
    damage: &Damage,
    stream: impl Fn(u64) -> ChaCha8Rng,
) -> Result<(), DamageError> {
    if damage.ageing > 0.0 {
        ageing::ageing(frag, damage.ageing as f32, &mut stream(11))?;
    }
    if damage.fading > 0.0 {
        fading::fading(frag, damage.fading as f32, &mut stream(12))?;
    }
    if damage.water > 0.0 {
        water::water(frag, damage.water as f32, &mut stream(13))?;
    }
    if damage.loss > 0.0 {
        loss::loss(frag, damage.loss as f32, &mut stream(14))?;
    }
    if damage.tape > 0.0 {
        tape::tape(frag, damage.tape as f32, &mut stream(15))?;
    }
    if damage.camera > 0.0 {
        camera::camera(frag, damage.camera as f32, &mut stream(16))?;
    }
    Ok(())
}
