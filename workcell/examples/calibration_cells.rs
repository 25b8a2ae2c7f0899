//! The calibration chain against the truth over several cells (seeds move the textures and
//! the sensor noise): one JSON line per cell, then the worst and the median of each error.
//! `cargo run --release -p folio-workcell --example calibration_cells -- [CELLS]` (7 by
//! default; folio-projector built in release first).

use folio_core::job::{CancelToken, Progress};
use folio_core::overlay_client::OverlayClient;
use folio_workcell::calibrate::{calibrate_cell, CalibrationCheck};
use folio_workcell::camera_source::WorkcellCamera;
use folio_workcell::layout::CellLayout;
use folio_workcell::projector_link::{projector_binary, HeadlessProjector};
use folio_workcell::world::{World, WorldSettings};

fn calibrate(seed: u64) -> anyhow::Result<CalibrationCheck> {
    let settings = WorldSettings::blank_page(3, seed, 10.0)?;
    let world = World::start(CellLayout::standard()?, &settings)?;
    let dir = tempfile::tempdir()?;
    let projector = HeadlessProjector::start(&projector_binary()?, dir.path(), [1920, 1080])?;
    let mut overlay = OverlayClient::connect(projector.socket(), "calibration cells")?;
    let mut camera = WorkcellCamera::new(&world, projector.frame_file().to_owned(), seed);
    let run = calibrate_cell(
        &world,
        &mut camera,
        &mut overlay,
        &Progress::silent(),
        &CancelToken::new(),
    )?;
    Ok(run.check)
}

/// One error of a check, by name.
type Part = fn(&CalibrationCheck) -> f64;

fn worst_and_median(values: &mut [f64]) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    (values[values.len() - 1], values[values.len() / 2])
}

fn main() -> anyhow::Result<()> {
    let cells: u64 = std::env::args().nth(1).map_or(Ok(7), |n| n.parse())?;
    anyhow::ensure!(cells > 0, "at least one cell");
    let mut checks = Vec::new();
    for seed in 1..=cells {
        let check = calibrate(seed)?;
        println!("{}", serde_json::json!({ "seed": seed, "check": check }));
        checks.push(check);
    }
    let parts: [(&str, Part); 7] = [
        ("reprojection RMS, px", |c| c.reprojection_rms_px),
        ("focal length, %", |c| c.focal_error_pct),
        ("camera -> projector, px", |c| c.projector_max_px),
        ("base_T_cam, mm", |c| c.base_t_cam_mm),
        ("base_T_cam, deg", |c| c.base_t_cam_deg),
        ("table plane, mm", |c| c.table_plane_max_mm),
        ("base_T_table, mm", |c| c.table_frame_max_mm),
    ];
    for (name, value) in parts {
        let mut values: Vec<f64> = checks.iter().map(value).collect();
        let (worst, median) = worst_and_median(&mut values);
        println!("{name}: worst {worst:.4}, median {median:.4}");
    }
    Ok(())
}
