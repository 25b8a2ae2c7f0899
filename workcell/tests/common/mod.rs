//! What the workcell's tests share: a world on a blank page, on free loopback ports.

use folio_workcell::world::WorldSettings;

/// A blank page of `pieces` undamaged pieces, the robot at `time_scale`.
pub fn blank_page_world(pieces: usize, seed: u64, time_scale: f64) -> WorldSettings {
    WorldSettings::blank_page(pieces, seed, time_scale).unwrap()
}
