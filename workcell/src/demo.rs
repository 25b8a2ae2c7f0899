//! A whole reconstruction on the virtual workcell, as `folio demo` runs it: calibrate the
//! cell from images, lay the pieces out, segment the detection area, locate every fragment in
//! the template, and for each one project its guidance, have it placed (by the robot, or by a
//! simulated hand at the projected target with a person's error), and check the placement by
//! camera; in automatic mode a placement outside tolerance is corrected once by the robot.
//! Every placement is also measured against the world's truth, which the pipeline never sees.

use crate::assembly::virtual_assembly;
use crate::calibrate::{calibrate_cell, next_frame, CalibrationCheck, CellDesign};
use crate::camera_source::WorkcellCamera;
use crate::layout::CellLayout;
use crate::pipeline::{resized, HandMove, Located, Pipeline};
use crate::projector_link::{projector_binary, HeadlessProjector};
use crate::world::{World, WorldSettings};
use crate::WorkcellError;
use folio_core::job::{CancelToken, Progress};
use folio_core::overlay::{Message, Reply, Scene};
use folio_core::overlay_client::OverlayClient;
use folio_core::placement::{PlacedBy, PlacementError, PlacementRecord};
use folio_core::{FragmentRecord, Similarity2};
use folio_eval::damage::DamageLevel;
use folio_robot::pick_place::executor::Cell;
use folio_robot::pick_place::PickPlaceConfig;
use folio_robot::sim::Noise;
use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use std::net::{IpAddr, Ipv4Addr};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A placement is correct within this distance of its true target, millimetres.
pub const CORRECT_MM: f64 = 1.0;

/// ... and within this angle, degrees.
pub const CORRECT_DEG: f64 = 1.0;

/// The page's longer side in the world's pictures of it, pixels.
const WORLD_PAGE_PX: i32 = 1200;

/// The person's error when placing by hand at the projected target: 1σ of the distance
/// (radial) and of the angle.
const HAND_ERROR_MM: f64 = 1.5;
const HAND_ERROR_DEG: f64 = 1.5;

/// How long connecting to the simulated arm may take.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// Projector frames written to the output, the first placements'.
const PROJECTOR_FRAMES_KEPT: usize = 3;

/// Who places the fragments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The robot, with one correction of a placement the camera finds out of tolerance.
    Automatic,
    /// A simulated person, at the projected target.
    Manual,
}

/// What to reconstruct and how.
#[derive(Debug, Clone)]
pub struct DemoSettings {
    /// The reference page (the template).
    pub template: PathBuf,
    /// How many pieces the page is torn into.
    pub fragments: usize,
    /// Seed of the tear, the damage, the scatter and the person's error.
    pub seed: u64,
    /// Damage of the pieces.
    pub damage: DamageLevel,
    /// Who places.
    pub mode: Mode,
    /// The localisation method.
    pub method: String,
    /// Simulated seconds per wall-clock second of the robot.
    pub time_scale: f64,
    /// Segmentation threads.
    pub threads: usize,
}

/// One fragment's placement.
#[derive(Debug, Clone, Serialize)]
pub struct DemoPlacement {
    /// The session's record (its error is the camera's).
    pub record: PlacementRecord,
    /// The world's piece it was.
    pub piece: usize,
    /// Its error against the world's truth.
    pub true_error: PlacementError,
    /// Whether it is within [`CORRECT_MM`] and [`CORRECT_DEG`] of the truth.
    pub correct: bool,
    /// Whether the robot put it right a second time.
    pub corrected: bool,
}

/// What a demo did.
#[derive(Debug, Clone, Serialize)]
pub struct DemoOutcome {
    /// Pieces in the world.
    pub fragments: usize,
    /// Fragments segmented in the detection area.
    pub segmented: usize,
    /// Fragments located in the template.
    pub located: usize,
    /// Placements within tolerance by the truth.
    pub placed_correctly: usize,
    /// Wall-clock seconds, calibration included.
    pub seconds: f64,
    /// The robot's time scale.
    pub time_scale: f64,
    /// Who placed.
    pub mode: Mode,
    /// The calibration's errors against the truth.
    pub calibration: CalibrationCheck,
    /// Every placement.
    pub placements: Vec<DemoPlacement>,
}

/// Runs the demo, writing its pictures, placements and calibration into `out`.
pub fn run_demo(
    settings: &DemoSettings,
    out: &Path,
    progress: &Progress,
    cancel: &CancelToken,
) -> Result<DemoOutcome, WorkcellError> {
    let started = Instant::now();
    std::fs::create_dir_all(out)
        .map_err(|e| WorkcellError::Invalid(format!("{}: cannot create the folder: {e}", out.display())))?;
    // The image reader's errors name the file.
    let reference = folio_vision::images::read_bgr(&settings.template)?;
    let (layout, page) = standard_cell_for(&reference)?;
    let world = World::start(
        layout.clone(),
        &WorldSettings {
            page,
            pieces: settings.fragments,
            seed: settings.seed,
            damage: settings.damage,
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            ports: [0, 0, 0],
            time_scale: settings.time_scale,
            noise: Noise::default(),
        },
    )?;
    let scratch = tempfile::tempdir().map_err(|e| WorkcellError::Invalid(format!("no temporary folder: {e}")))?;
    let mut projector = HeadlessProjector::start(&projector_binary()?, scratch.path(), layout.projector_size)?;
    let mut overlay = OverlayClient::connect(projector.socket(), "folio demo")
        .map_err(|e| WorkcellError::Projector(e.to_string()))?;
    let mut camera = WorkcellCamera::new(&world, projector.frame_file().to_owned(), settings.seed);
    progress.say("calibrating the cell from its camera");
    let calibration = calibrate_cell(&world, &mut camera, &mut overlay, &Progress::silent(), cancel)?;
    let file = calibration.file;
    file.save(&out.join("calibration.json"))
        .map_err(|e| WorkcellError::Invalid(e.to_string()))?;

    world.lay_out();
    show(&mut overlay, &mut projector, Scene::default())?;
    let first = next_frame(&mut camera)?;
    save(&out.join("camera-start.png"), &first)?;

    progress.say("segmenting the detection area");
    let frame_size = [first.cols(), first.rows()];
    let site = CellDesign::of(&layout).site;
    let name = settings.template.display().to_string();
    let pipeline = Pipeline::new(file.clone(), site, &reference, &name, &settings.method, frame_size)?;
    let fragments = pipeline.detect(&first, settings.threads)?;
    let located = pipeline.locate(&first, &fragments, progress, cancel)?;
    let located_count = located.len();
    let area = *pipeline.area();
    let template_size = area.template_size;

    let mut cell = Cell::connect(world.sim.addresses(), CONNECT_TIMEOUT).map_err(robot)?;
    let reconstruction = pipeline.reconstruction_rect();
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let mut placements = Vec::new();
    let mut waiting: Vec<&Located> = located.iter().collect();
    progress.set_total(located.len() as u64, "placing");
    while let Some(next) = (!waiting.is_empty()).then(|| waiting.remove(0)) {
        if cancel.is_cancelled() {
            break;
        }
        let Some(piece) = world.piece_under_pixel(next.record.centroid_point()) else {
            progress.step(&format!(
                "fragment {}: no piece of the world lies there",
                next.record.index
            ));
            continue;
        };
        let before = next_frame(&mut camera)?;
        let scene = pipeline.guidance(next, waiting.iter().map(|p| &p.record).collect())?;
        let guidance = show(&mut overlay, &mut projector, scene)?;
        if placements.len() < PROJECTOR_FRAMES_KEPT {
            save(
                &out.join(format!("projector-{:02}.png", placements.len() + 1)),
                &guidance,
            )?;
        }
        let placed_by = match settings.mode {
            Mode::Automatic => {
                robot_place(&mut cell, &pipeline, &next.record, &next.template_t_frame)?;
                PlacedBy::Robot
            }
            Mode::Manual => {
                hand_place(
                    &world,
                    piece,
                    &pipeline.hand_move(&next.record, &next.template_t_frame)?,
                    &mut rng,
                )?;
                PlacedBy::Hand
            }
        };
        show(&mut overlay, &mut projector, Scene::default())?;
        let after = next_frame(&mut camera)?;
        let mut measured = pipeline.measure(&after, &before)?;
        let mut corrected = false;
        let out_of_tolerance = measured
            .as_ref()
            .is_none_or(|m| !m.error.within(CORRECT_MM, CORRECT_DEG));
        if settings.mode == Mode::Automatic && out_of_tolerance {
            if let Some(m) = &measured {
                robot_place(&mut cell, &pipeline, &m.record, &m.template_t_frame)?;
                let again = next_frame(&mut camera)?;
                measured = pipeline.measure(&again, &before)?;
                corrected = true;
            }
        }
        let true_error = world
            .true_error(piece, &area.table_t_template, template_size)
            .ok_or_else(|| WorkcellError::Invalid(format!("piece {piece} is gone")))?;
        let correct = true_error.within(CORRECT_MM, CORRECT_DEG);
        progress.step(&format!(
            "fragment {}: {:.2} mm, {:.2} deg off (camera: {})",
            next.record.index,
            true_error.distance_mm,
            true_error.angle_deg,
            measured.as_ref().map_or("not found".into(), |m| format!(
                "{:.2} mm, {:.2} deg",
                m.error.distance_mm, m.error.angle_deg
            ))
        ));
        placements.push(DemoPlacement {
            record: PlacementRecord {
                error: measured.map(|m| m.error),
                ..pipeline.placement_record(next, placed_by)
            },
            piece,
            true_error,
            correct,
            corrected,
        });
    }
    let last = next_frame(&mut camera)?;
    save(
        &out.join("camera-reconstruction.png"),
        &Mat::roi(&last, reconstruction)?.try_clone()?,
    )?;
    let pieces = located
        .iter()
        .map(|p| {
            Ok((
                p.cutout.try_clone()?,
                p.template_t_frame.then_after(&p.record.frame_t_cutout()),
            ))
        })
        .collect::<Result<Vec<_>, WorkcellError>>()?;
    save(
        &out.join("assembly.png"),
        &virtual_assembly(pipeline.template_image(), &pieces)?,
    )?;
    let outcome = DemoOutcome {
        fragments: settings.fragments,
        segmented: fragments.len(),
        located: located_count,
        placed_correctly: placements.iter().filter(|p| p.correct).count(),
        seconds: started.elapsed().as_secs_f64(),
        time_scale: settings.time_scale,
        mode: settings.mode,
        calibration: calibration.check,
        placements,
    };
    let json = serde_json::to_string_pretty(&outcome).map_err(|e| WorkcellError::Invalid(e.to_string()))?;
    std::fs::write(out.join("placements.json"), json + "\n")
        .map_err(|e| WorkcellError::Invalid(format!("{}: cannot write: {e}", out.display())))?;
    Ok(outcome)
}

fn robot(error: impl std::fmt::Display) -> WorkcellError {
    WorkcellError::Robot(error.to_string())
}

/// Shows `scene` and returns the frame the projector drew for it.
fn show(overlay: &mut OverlayClient, projector: &mut HeadlessProjector, scene: Scene) -> Result<Mat, WorkcellError> {
    match overlay.send(&Message::Scene(scene)) {
        Ok(Reply::Ok) => projector.frame(),
        Ok(other) => Err(WorkcellError::Projector(format!("the projector answered {other:?}"))),
        Err(error) => Err(WorkcellError::Projector(error.to_string())),
    }
}

fn save(path: &Path, image: &Mat) -> Result<(), WorkcellError> {
    if imgcodecs::imwrite(&*path.to_string_lossy(), image, &Vector::new())? {
        Ok(())
    } else {
        Err(WorkcellError::Invalid(format!("{}: cannot write", path.display())))
    }
}

/// The standard cell with its paper shaped like `reference`'s page, and that page at the
/// world's resolution (`WORLD_PAGE_PX` along its longer side).
pub fn standard_cell_for(reference: &Mat) -> Result<(CellLayout, Mat), WorkcellError> {
    let layout = CellLayout::standard()?.with_page(reference.cols(), reference.rows());
    Ok((layout, resized(reference, WORLD_PAGE_PX)?))
}

/// The robot's pick of `record` (located at `template_t_frame`) and place at its target.
fn robot_place(
    cell: &mut Cell,
    pipeline: &Pipeline,
    record: &FragmentRecord,
    template_t_frame: &Similarity2,
) -> Result<(), WorkcellError> {
    let plan = pipeline.robot_plan(record, template_t_frame, &PickPlaceConfig::default())?;
    cell.pick_and_place(&plan).map_err(robot)?;
    Ok(())
}

/// A person puts piece `piece` where the projector shows its target, with a person's error:
/// the move they follow is the system's (its location and the calibration), drawn on the
/// table, and they match the piece's edge to it.
fn hand_place(world: &World, piece: usize, shown: &HandMove, rng: &mut ChaCha8Rng) -> Result<(), WorkcellError> {
    let axis_m = HAND_ERROR_MM * std::f64::consts::FRAC_1_SQRT_2 * 1e-3;
    let offset = Normal::new(0.0, axis_m).map_err(|e| WorkcellError::Invalid(e.to_string()))?;
    let turn = Normal::new(0.0, HAND_ERROR_DEG.to_radians()).map_err(|e| WorkcellError::Invalid(e.to_string()))?;
    let held = HandMove {
        to_m: [shown.to_m[0] + offset.sample(rng), shown.to_m[1] + offset.sample(rng)],
        turn_rad: shown.turn_rad + turn.sample(rng),
        ..*shown
    };
    world.move_piece(piece, &held)
}
