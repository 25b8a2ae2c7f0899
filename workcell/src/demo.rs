//! A whole reconstruction on the virtual workcell, as `folio demo` runs it: calibrate the
//! cell from images, lay the pieces out, segment the detection area, locate every fragment in
//! the template, and for each one project its guidance, have it placed (by the robot, or by a
//! simulated hand at the projected target with a person's error), and check the placement by
//! camera; in automatic mode a placement outside tolerance is corrected once by the robot.
//! Every placement is also measured against the world's truth, which the pipeline never sees.

use crate::assembly::virtual_assembly;
use crate::calibrate::{calibrate_cell, next_frame, CalibrationCheck};
use crate::camera_source::WorkcellCamera;
use crate::cell_map::CellMap;
use crate::check::{changed_fragment, placement_error};
use crate::guidance::{guidance_scene, Guided};
use crate::layout::{CellLayout, TableRect};
use crate::projector_link::{projector_binary, HeadlessProjector};
use crate::world::{World, WorldSettings};
use crate::WorkcellError;
use folio_core::job::{CancelToken, Progress};
use folio_core::overlay::{Message, Reply, Scene};
use folio_core::overlay_client::OverlayClient;
use folio_core::placement::{PlacedBy, PlacementError, PlacementRecord};
use folio_core::reconstruction::ReconstructionArea;
use folio_core::{CalibrationFile, FragmentRecord, Similarity2};
use folio_eval::damage::DamageLevel;
use folio_robot::pick_place::executor::Cell;
use folio_robot::pick_place::{plan, PickPlaceConfig};
use folio_robot::sim::Noise;
use folio_vision::cache::FeatureCache;
use folio_vision::locate_batch::{locate_batch, FragmentSource};
use folio_vision::onnx::ModelStore;
use folio_vision::pose_polish::{polish_pose, PolishParams};
use folio_vision::segment::instances::fragment_from_mask;
use folio_vision::segment::{SegmentMethod, SegmentedFragment, Segmenter};
use folio_vision::{method_by_name, FragmentImage, Matcher, Template};
use nalgebra::Point2;
use opencv::core::{Mat, Rect, Size, Vector};
use opencv::imgcodecs;
use opencv::imgproc;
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

/// Template pixels per camera pixel on the table, and the cut-outs' enlargement to match.
const TEMPLATE_OVERSAMPLING: f64 = 2.0;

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

/// One located fragment, waiting for its turn.
struct Pending {
    record: FragmentRecord,
    cutout: Mat,
    template_t_frame: Similarity2,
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
    let map = CellMap::new(&file)?;

    world.lay_out();
    show(&mut overlay, &mut projector, Scene::default())?;
    let first = next_frame(&mut camera)?;
    save(&out.join("camera-start.png"), &first)?;

    progress.say("segmenting the detection area");
    let detection = inner_rect(&map, &layout.detection_area, &first)?;
    let fragments = segment_region(&first, detection, settings.threads)?;
    let camera_px_per_m = px_per_m_on_table(&map, detection)?;
    let template_long = (TEMPLATE_OVERSAMPLING * layout.page_long_side_m * camera_px_per_m).round() as i32;
    let template_image = resized(&reference, template_long)?;
    let template = Template::from_image(&settings.template.display().to_string(), &template_image)?;
    let template_size = [template_image.cols() as u32, template_image.rows() as u32];
    let area = reconstruction_area(&layout.reconstruction_area, template_size, layout.page_long_side_m)?;
    let method = method_by_name(&settings.method)?;
    let located = locate_all(method.as_ref(), &template, &first, &fragments, progress, cancel)?;
    let located_count = located.len();

    let mut cell = Cell::connect(world.sim.addresses(), CONNECT_TIMEOUT).map_err(robot)?;
    let reconstruction = inner_rect(&map, &layout.reconstruction_area, &first)?;
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let mut placements = Vec::new();
    let mut waiting: Vec<&Pending> = located.iter().collect();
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
        let guided = Guided {
            selected: &next.record,
            template_t_frame: &next.template_t_frame,
            others: waiting.iter().map(|p| &p.record).collect(),
        };
        let guidance = show(&mut overlay, &mut projector, guidance_scene(&map, &area, &guided)?)?;
        if placements.len() < PROJECTOR_FRAMES_KEPT {
            save(
                &out.join(format!("projector-{:02}.png", placements.len() + 1)),
                &guidance,
            )?;
        }
        let placed_by = match settings.mode {
            Mode::Automatic => {
                robot_place(&mut cell, &file, &area, &next.record, &next.template_t_frame, &layout)?;
                PlacedBy::Robot
            }
            Mode::Manual => {
                hand_place(&world, piece, &area, &next.template_t_frame, &mut rng)?;
                PlacedBy::Hand
            }
        };
        show(&mut overlay, &mut projector, Scene::default())?;
        let after = next_frame(&mut camera)?;
        let mut measured = measure(&after, &before, reconstruction, method.as_ref(), &template, &map, &area)?;
        let mut corrected = false;
        let out_of_tolerance = measured
            .as_ref()
            .is_none_or(|(_, _, error)| !error.within(CORRECT_MM, CORRECT_DEG));
        if settings.mode == Mode::Automatic && out_of_tolerance {
            if let Some((record, pose, _)) = &measured {
                robot_place(&mut cell, &file, &area, record, pose, &layout)?;
                let again = next_frame(&mut camera)?;
                measured = measure(&again, &before, reconstruction, method.as_ref(), &template, &map, &area)?;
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
            measured.as_ref().map_or("not found".into(), |(_, _, e)| format!(
                "{:.2} mm, {:.2} deg",
                e.distance_mm, e.angle_deg
            ))
        ));
        placements.push(DemoPlacement {
            record: PlacementRecord {
                fragment: next.record.index,
                template_t_frame: next.template_t_frame,
                target: area.target_of(&next.template_t_frame, next.record.centroid_point()),
                placed_by,
                error: measured.map(|(_, _, error)| error),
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
    save(&out.join("assembly.png"), &virtual_assembly(&template_image, &pieces)?)?;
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

/// `image` resized so that its longer side is `longest` pixels.
fn resized(image: &Mat, longest: i32) -> Result<Mat, WorkcellError> {
    let factor = f64::from(longest) / f64::from(image.cols().max(image.rows()).max(1));
    let size = Size::new(
        (f64::from(image.cols()) * factor).round().max(1.0) as i32,
        (f64::from(image.rows()) * factor).round().max(1.0) as i32,
    );
    let mut out = Mat::default();
    let interpolation = if factor < 1.0 {
        imgproc::INTER_AREA
    } else {
        imgproc::INTER_CUBIC
    };
    imgproc::resize(image, &mut out, size, 0.0, 0.0, interpolation)?;
    Ok(out)
}

/// The largest axis-aligned frame rectangle inside the camera's view of `area`.
fn inner_rect(map: &CellMap, area: &TableRect, frame: &Mat) -> Result<Rect, WorkcellError> {
    let [tl, tr, br, bl] = area.corners().map(|p| map.pixel_of_table(p));
    let (tl, tr, br, bl) = (tl?, tr?, br?, bl?);
    let left = tl.x.max(bl.x).ceil().max(0.0) as i32;
    let right = (tr.x.min(br.x).floor() as i32).min(frame.cols());
    let top = tl.y.max(tr.y).ceil().max(0.0) as i32;
    let bottom = (bl.y.min(br.y).floor() as i32).min(frame.rows());
    if right - left < 64 || bottom - top < 64 {
        return Err(WorkcellError::Invalid(format!(
            "the area {:?}..{:?} m is not in the camera's view",
            area.min, area.max
        )));
    }
    Ok(Rect::new(left, top, right - left, bottom - top))
}

/// Camera pixels per metre on the table at the middle of `region`.
fn px_per_m_on_table(map: &CellMap, region: Rect) -> Result<f64, WorkcellError> {
    let centre = Point2::new(
        f64::from(region.x + region.width / 2),
        f64::from(region.y + region.height / 2),
    );
    let step = 100.0;
    let a = map.table_of_pixel(centre)?;
    let b = map.table_of_pixel(centre + nalgebra::Vector2::new(step, 0.0))?;
    Ok(step / (b - a).norm())
}

/// The template centred in the reconstruction area at the page's scale, turned a quarter
/// when its long side fits the area's only that way.
fn reconstruction_area(
    rect: &TableRect,
    template_size: [u32; 2],
    page_long_side_m: f64,
) -> Result<ReconstructionArea, WorkcellError> {
    let metres_per_px = page_long_side_m / f64::from(template_size[0].max(template_size[1]));
    let (w, h) = (
        f64::from(template_size[0]) * metres_per_px,
        f64::from(template_size[1]) * metres_per_px,
    );
    let [aw, ah] = rect.size();
    let yaw = if w <= aw && h <= ah {
        0.0
    } else if h <= aw && w <= ah {
        std::f64::consts::FRAC_PI_2
    } else {
        return Err(WorkcellError::Invalid(format!(
            "a {:.0} x {:.0} mm page does not fit the {:.0} x {:.0} mm reconstruction area",
            w * 1e3,
            h * 1e3,
            aw * 1e3,
            ah * 1e3
        )));
    };
    ReconstructionArea::centred(template_size, metres_per_px, rect.centre(), yaw)
        .map_err(|e| WorkcellError::Invalid(e.to_string()))
}

/// The fragments found in `region` of `frame`, numbered top to bottom, in frame pixels.
fn segment_region(frame: &Mat, region: Rect, threads: usize) -> Result<Vec<SegmentedFragment>, WorkcellError> {
    let store = ModelStore::in_user_cache_dir();
    let mut segmenter = Segmenter::new(SegmentMethod::Classical, &store, threads)?;
    let crop = Mat::roi(frame, region)?.try_clone()?;
    let found = segmenter.segment(&crop, "detection area")?;
    let mut fragments = Vec::with_capacity(found.len());
    for fragment in found {
        let [x, y, w, h] = fragment.record.bbox;
        let mut placed = fragment_from_mask(fragment.mask, Rect::new(region.x + x, region.y + y, w, h))?;
        placed.record.index = fragment.record.index;
        placed.record.source = "camera frame".into();
        fragments.push(placed);
    }
    Ok(fragments)
}

/// The BGRA cut-out of a fragment of `frame`, enlarged by [`TEMPLATE_OVERSAMPLING`], and the
/// map from frame pixels to it.
fn enlarged_cutout(frame: &Mat, fragment: &SegmentedFragment) -> Result<(Mat, Similarity2), WorkcellError> {
    let record = &fragment.record;
    let [_, _, w, h] = record.bbox;
    let cutout = fragment.cutout(frame)?;
    let size = Size::new(
        (f64::from(w) * TEMPLATE_OVERSAMPLING).round() as i32,
        (f64::from(h) * TEMPLATE_OVERSAMPLING).round() as i32,
    );
    let mut enlarged = Mat::default();
    imgproc::resize(&cutout, &mut enlarged, size, 0.0, 0.0, imgproc::INTER_CUBIC)?;
    let enlarged_t_frame =
        Similarity2::resize_map((w, h), (size.width, size.height)).then_after(&record.frame_t_cutout().inverse());
    Ok((enlarged, enlarged_t_frame))
}

/// Every fragment located in the template, with its pose from frame pixels.
fn locate_all(
    method: &dyn Matcher,
    template: &Template,
    frame: &Mat,
    fragments: &[SegmentedFragment],
    progress: &Progress,
    cancel: &CancelToken,
) -> Result<Vec<Pending>, WorkcellError> {
    let mut maps = Vec::new();
    let mut images = Vec::new();
    let mut sources = Vec::new();
    for fragment in fragments {
        let (enlarged, enlarged_t_frame) = enlarged_cutout(frame, fragment)?;
        let image = FragmentImage::from_bgra(&format!("fragment {}", fragment.record.index), &enlarged)?;
        maps.push(enlarged_t_frame);
        sources.push(FragmentSource::Image(image.clone()));
        images.push(image);
    }
    let batch = locate_batch(method, template, &FeatureCache::disabled(), sources, progress, cancel)?;
    let mut located = Vec::new();
    let found_with = batch.outcomes.into_iter().zip(fragments).zip(maps).zip(&images);
    for (((outcome, fragment), enlarged_t_frame), image) in found_with {
        match outcome.located {
            Ok(Some(found)) => {
                let pose = polished(image, template, &found.pose)?;
                located.push(Pending {
                    record: fragment.record.clone(),
                    cutout: fragment.cutout(frame)?,
                    template_t_frame: pose.then_after(&enlarged_t_frame),
                });
            }
            Ok(None) => tracing::warn!("{}: not located", outcome.fragment),
            Err(error) => tracing::warn!("{}: {error}", outcome.fragment),
        }
    }
    Ok(located)
}

/// Where the fragment placed between `before` and `after` lies, located again, and its
/// error; `None` when no change is seen or the fragment is not located.
fn measure(
    after: &Mat,
    before: &Mat,
    region: Rect,
    method: &dyn Matcher,
    template: &Template,
    map: &CellMap,
    area: &ReconstructionArea,
) -> Result<Option<(FragmentRecord, Similarity2, PlacementError)>, WorkcellError> {
    let Some(placed) = changed_fragment(before, after, region)? else {
        return Ok(None);
    };
    let (enlarged, enlarged_t_frame) = enlarged_cutout(after, &placed)?;
    let image = FragmentImage::from_bgra("placed fragment", &enlarged)?;
    let batch = locate_batch(
        method,
        template,
        &FeatureCache::disabled(),
        vec![FragmentSource::Image(image.clone())],
        &Progress::silent(),
        &CancelToken::new(),
    )?;
    let Some(Ok(Some(found))) = batch.outcomes.into_iter().next().map(|outcome| outcome.located) else {
        return Ok(None);
    };
    let pose = polished(&image, template, &found.pose)?.then_after(&enlarged_t_frame);
    let error = placement_error(map, area, &pose, placed.record.centroid_point())?;
    Ok(Some((placed.record, pose, error)))
}

/// The located pose polished against the template under it, or as located where the polish
/// is refused.
fn polished(image: &FragmentImage, template: &Template, pose: &Similarity2) -> Result<Similarity2, WorkcellError> {
    Ok(polish_pose(image, template, pose, &PolishParams::default())?.unwrap_or(*pose))
}

/// The robot's pick of `record` (located at `template_t_frame`) and place at its target.
fn robot_place(
    cell: &mut Cell,
    file: &CalibrationFile,
    area: &ReconstructionArea,
    record: &FragmentRecord,
    template_t_frame: &Similarity2,
    layout: &CellLayout,
) -> Result<(), WorkcellError> {
    let poses = area
        .pick_and_place(file, record, template_t_frame, layout.paper_thickness_m)
        .map_err(|e| WorkcellError::Invalid(e.to_string()))?;
    let plan = plan(&poses.pick, &poses.place, &PickPlaceConfig::default()).map_err(robot)?;
    cell.pick_and_place(&plan).map_err(robot)?;
    Ok(())
}

/// A person puts piece `piece` where the projector shows its target, with a person's error:
/// the outline they follow is the system's (its location and the calibration), drawn on the
/// table, and they match the piece's edge to it.
fn hand_place(
    world: &World,
    piece: usize,
    area: &ReconstructionArea,
    template_t_frame: &Similarity2,
    rng: &mut ChaCha8Rng,
) -> Result<(), WorkcellError> {
    let gone = || WorkcellError::Invalid(format!("piece {piece} is not on the table"));
    let (lies, _) = world.table_h_piece(piece).ok_or_else(gone)?;
    let centroid = world.pieces.get(piece).ok_or_else(gone)?.centroid_px;
    let along = centroid + nalgebra::Vector2::new(50.0, 0.0);
    let shown = |p: Point2<f64>| -> Result<Point2<f64>, WorkcellError> {
        let pixel = world.layout.true_pixel_of_table(lies.apply(p)).ok_or_else(gone)?;
        Ok(area.table_t_template.apply(template_t_frame.apply(pixel)))
    };
    let (a, b) = (shown(centroid)?, shown(along)?);
    let axis_mm = HAND_ERROR_MM * std::f64::consts::FRAC_1_SQRT_2 * 1e-3;
    let offset = Normal::new(0.0, axis_mm).map_err(|e| WorkcellError::Invalid(e.to_string()))?;
    let turn = Normal::new(0.0, HAND_ERROR_DEG.to_radians()).map_err(|e| WorkcellError::Invalid(e.to_string()))?;
    let centre = Point2::new(a.x + offset.sample(rng), a.y + offset.sample(rng));
    let yaw = (b - a).y.atan2((b - a).x) + turn.sample(rng);
    world.put_piece(piece, centre, yaw);
    Ok(())
}
