//! What the workcell's tests share: a world on a blank page, on free loopback ports.

use folio_eval::damage::DamageLevel;
use folio_workcell::world::WorldSettings;
use opencv::core::{Mat, Scalar, CV_8UC3};

/// A blank page of `pieces` undamaged pieces, the robot at `time_scale`.
pub fn blank_page_world(pieces: usize, seed: u64, time_scale: f64) -> WorldSettings {
    WorldSettings {
        page: Mat::new_rows_cols_with_default(800, 600, CV_8UC3, Scalar::new(225.0, 230.0, 235.0, 0.0)).unwrap(),
        pieces,
        seed,
        damage: DamageLevel::None,
        host: "127.0.0.1".parse().unwrap(),
        ports: [0, 0, 0],
        time_scale,
        noise: Default::default(),
    }
}
