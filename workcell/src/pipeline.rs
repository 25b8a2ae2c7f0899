//! The reconstruction's steps on a calibrated cell, shared by `folio demo` and the operator
//! console: find the fragments in the detection area, locate each in the template, draw its
//! guidance, plan the robot's pick and place or a person's move, and measure a placement by
//! camera. Nothing here knows the world's truth; every step works from camera frames and the
//! calibration alone.

use crate::cell_map::CellMap;
use crate::check::{changed_fragment, placement_error};
use crate::guidance::{guidance_scene, Guided};
use crate::layout::TableRect;
use crate::WorkcellError;
use folio_core::job::{CancelToken, Progress};
use folio_core::overlay::Scene;
use folio_core::placement::{PlacedBy, PlacementError, PlacementRecord};
use folio_core::reconstruction::ReconstructionArea;
use folio_core::{CalibrationFile, FragmentRecord, Similarity2};
use folio_robot::pick_place::{plan, PickPlaceConfig, PickPlacePlan};
use folio_vision::cache::FeatureCache;
use folio_vision::locate_batch::{locate_batch, FragmentSource};
use folio_vision::onnx::ModelStore;
use folio_vision::pose_polish::{polish_pose, PolishParams};
use folio_vision::segment::instances::fragment_from_mask;
use folio_vision::segment::{SegmentMethod, SegmentedFragment, Segmenter};
use folio_vision::{method_by_name, FragmentImage, Matcher, Template};
use nalgebra::{Point2, Vector2};
use opencv::core::{Mat, Rect, Size};
use opencv::imgproc;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

/// Template pixels per camera pixel on the table, and the cut-outs' enlargement to match.
const TEMPLATE_OVERSAMPLING: f64 = 2.0;

/// Where the work happens on the table, and the paper it is done with: part of a cell's
/// design (a real cell configures it; `folio-workcell` serves its own).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TableSite {
    /// Where the fragments are laid out to be found, table metres.
    pub detection_area: TableRect,
    /// Where the page is put back together, table metres.
    pub reconstruction_area: TableRect,
    /// The page's longer side on paper, metres: the template's scale on the table.
    pub page_long_side_m: f64,
    /// The paper's thickness, metres (the gripper's place height).
    pub paper_thickness_m: f64,
}

/// A fragment found in the detection area and located in the template.
#[derive(Debug, Clone)]
pub struct Located {
    /// Its record, in camera-frame pixels.
    pub record: FragmentRecord,
    /// Its BGRA cut-out from the frame it was found in.
    pub cutout: Mat,
    /// Camera-frame pixels to template pixels.
    pub template_t_frame: Similarity2,
    /// The verification score of its pose, where the method verifies.
    pub verification: Option<f64>,
}

/// A placement as the camera sees it: the fragment found where it was put, located again.
#[derive(Debug, Clone)]
pub struct Measured {
    /// The placed fragment, in camera-frame pixels.
    pub record: FragmentRecord,
    /// Its pose, camera-frame pixels to template pixels.
    pub template_t_frame: Similarity2,
    /// How far it lies from its target.
    pub error: PlacementError,
}

/// What a person does to put a fragment on its target: take it where it lies, set its
/// centroid down on the target, turned by `turn_rad`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandMove {
    /// Where its centroid lies now, table metres.
    pub from_m: [f64; 2],
    /// Where its centroid goes, table metres.
    pub to_m: [f64; 2],
    /// How far it turns, radians (counter-clockwise seen from above the table's z).
    pub turn_rad: f64,
}

/// One template on one calibrated cell, with the frames' regions and the method.
pub struct Pipeline {
    file: CalibrationFile,
    site: TableSite,
    template: Template,
    template_image: Mat,
    area: ReconstructionArea,
    method: Box<dyn Matcher>,
    detection: Rect,
    reconstruction: Rect,
}

impl Pipeline {
    /// The pipeline for `reference` (named `name`) on the cell calibrated by `file`, whose
    /// camera frames are `frame_size` (width, height) pixels; `method` locates.
    pub fn new(
        file: CalibrationFile,
        site: TableSite,
        reference: &Mat,
        name: &str,
        method: &str,
        frame_size: [i32; 2],
    ) -> Result<Self, WorkcellError> {
        let map = CellMap::new(&file)?;
        let detection = inner_rect(&map, &site.detection_area, frame_size)?;
        let reconstruction = inner_rect(&map, &site.reconstruction_area, frame_size)?;
        let camera_px_per_m = px_per_m_on_table(&map, detection)?;
        let template_long = (TEMPLATE_OVERSAMPLING * site.page_long_side_m * camera_px_per_m).round() as i32;
        let template_image = resized(reference, template_long)?;
        let template = Template::from_image(name, &template_image)?;
        let template_size = [template_image.cols() as u32, template_image.rows() as u32];
        let area = reconstruction_area(&site.reconstruction_area, template_size, site.page_long_side_m)?;
        let method = method_by_name(method)?;
        Ok(Self {
            file,
            site,
            template,
            template_image,
            area,
            method,
            detection,
            reconstruction,
        })
    }

    /// The calibration it works from.
    pub fn calibration(&self) -> &CalibrationFile {
        &self.file
    }

    /// The calibration's maps between camera, table and projector.
    pub fn map(&self) -> Result<CellMap<'_>, WorkcellError> {
        CellMap::new(&self.file)
    }

    /// Where the template lies in the reconstruction area.
    pub fn area(&self) -> &ReconstructionArea {
        &self.area
    }

    /// The template at the scale it is matched at.
    pub fn template_image(&self) -> &Mat {
        &self.template_image
    }

    /// The frame's rectangle inside the detection area.
    pub fn detection_rect(&self) -> Rect {
        self.detection
    }

    /// The frame's rectangle inside the reconstruction area.
    pub fn reconstruction_rect(&self) -> Rect {
        self.reconstruction
    }

    /// The fragments lying in the detection area of `frame`, numbered top to bottom, in frame
    /// pixels; segmentation runs on `threads` threads.
    pub fn detect(&self, frame: &Mat, threads: usize) -> Result<Vec<SegmentedFragment>, WorkcellError> {
        let store = ModelStore::in_user_cache_dir();
        let mut segmenter = Segmenter::new(SegmentMethod::Classical, &store, threads)?;
        let crop = Mat::roi(frame, self.detection)?.try_clone()?;
        let found = segmenter.segment(&crop, "detection area")?;
        let mut fragments = Vec::with_capacity(found.len());
        for fragment in found {
            let [x, y, w, h] = fragment.record.bbox;
            let region = Rect::new(self.detection.x + x, self.detection.y + y, w, h);
            let mut placed = fragment_from_mask(fragment.mask, region)?;
            placed.record.index = fragment.record.index;
            placed.record.source = "camera frame".into();
            fragments.push(placed);
        }
        Ok(fragments)
    }

    /// Every fragment of `fragments` (found in `frame`) located in the template, in their
    /// order; those not located are left out, with a warning in the log. One progress step
    /// per fragment; a cancel ends the batch with what was located.
    pub fn locate(
        &self,
        frame: &Mat,
        fragments: &[SegmentedFragment],
        progress: &Progress,
        cancel: &CancelToken,
    ) -> Result<Vec<Located>, WorkcellError> {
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
        let cache = FeatureCache::disabled();
        let batch = locate_batch(self.method.as_ref(), &self.template, &cache, sources, progress, cancel)?;
        let mut located = Vec::new();
        let found_with = batch.outcomes.into_iter().zip(fragments).zip(maps).zip(&images);
        for (((outcome, fragment), enlarged_t_frame), image) in found_with {
            match outcome.located {
                Ok(Some(found)) => {
                    let pose = self.polished(image, &found.pose)?;
                    located.push(Located {
                        record: fragment.record.clone(),
                        cutout: fragment.cutout(frame)?,
                        template_t_frame: pose.then_after(&enlarged_t_frame),
                        verification: found.verification,
                    });
                }
                Ok(None) => tracing::warn!("{}: not located", outcome.fragment),
                Err(error) => tracing::warn!("{}: {error}", outcome.fragment),
            }
        }
        Ok(located)
    }

    /// The projector's guidance for `selected`: its outline and orientation at its target,
    /// with boxes and numbers on `others` in the detection area.
    pub fn guidance(&self, selected: &Located, others: Vec<&FragmentRecord>) -> Result<Scene, WorkcellError> {
        let guided = Guided {
            selected: &selected.record,
            template_t_frame: &selected.template_t_frame,
            others,
        };
        guidance_scene(&self.map()?, &self.area, &guided)
    }

    /// The robot's pick of `record` (located at `template_t_frame`) and place at its target,
    /// planned with `config` within its limits.
    pub fn robot_plan(
        &self,
        record: &FragmentRecord,
        template_t_frame: &Similarity2,
        config: &PickPlaceConfig,
    ) -> Result<PickPlacePlan, WorkcellError> {
        let poses = self
            .area
            .pick_and_place(&self.file, record, template_t_frame, self.site.paper_thickness_m)
            .map_err(|e| WorkcellError::Invalid(e.to_string()))?;
        plan(&poses.pick, &poses.place, config).map_err(|e| WorkcellError::Robot(e.to_string()))
    }

    /// The record of placing `located` at its target, by `placed_by`, not measured yet.
    pub fn placement_record(&self, located: &Located, placed_by: PlacedBy) -> PlacementRecord {
        PlacementRecord {
            fragment: located.record.index,
            template_t_frame: located.template_t_frame,
            target: self
                .area
                .target_of(&located.template_t_frame, located.record.centroid_point()),
            placed_by,
            error: None,
        }
    }

    /// The move a person makes to put `record` (located at `template_t_frame`) on its
    /// target: the centroid's way and the turn, from the calibration alone.
    pub fn hand_move(
        &self,
        record: &FragmentRecord,
        template_t_frame: &Similarity2,
    ) -> Result<HandMove, WorkcellError> {
        let map = self.map()?;
        let centroid = record.centroid_point();
        let along = centroid + Vector2::new(50.0, 0.0);
        let (now, now_along) = (map.table_of_pixel(centroid)?, map.table_of_pixel(along)?);
        let target = |p: Point2<f64>| self.area.table_t_template.apply(template_t_frame.apply(p));
        let (to, to_along) = (target(centroid), target(along));
        let angle = |v: Vector2<f64>| v.y.atan2(v.x);
        let turn = angle(to_along - to) - angle(now_along - now);
        Ok(HandMove {
            from_m: [now.x, now.y],
            to_m: [to.x, to.y],
            turn_rad: turn.sin().atan2(turn.cos()),
        })
    }

    /// Where the fragment placed between `before` and `after` lies, located again, and its
    /// error; `None` when no change is seen in the reconstruction area or the fragment is not
    /// located.
    pub fn measure(&self, after: &Mat, before: &Mat) -> Result<Option<Measured>, WorkcellError> {
        let Some(placed) = changed_fragment(before, after, self.reconstruction)? else {
            return Ok(None);
        };
        let (enlarged, enlarged_t_frame) = enlarged_cutout(after, &placed)?;
        let image = FragmentImage::from_bgra("placed fragment", &enlarged)?;
        let batch = locate_batch(
            self.method.as_ref(),
            &self.template,
            &FeatureCache::disabled(),
            vec![FragmentSource::Image(image.clone())],
            &Progress::silent(),
            &CancelToken::new(),
        )?;
        let Some(Ok(Some(found))) = batch.outcomes.into_iter().next().map(|outcome| outcome.located) else {
            return Ok(None);
        };
        let pose = self.polished(&image, &found.pose)?.then_after(&enlarged_t_frame);
        let error = placement_error(&self.map()?, &self.area, &pose, placed.record.centroid_point())?;
        Ok(Some(Measured {
            record: placed.record,
            template_t_frame: pose,
            error,
        }))
    }

    /// The located pose polished against the template under it, or as located where the
    /// polish is refused.
    fn polished(&self, image: &FragmentImage, pose: &Similarity2) -> Result<Similarity2, WorkcellError> {
        Ok(polish_pose(image, &self.template, pose, &PolishParams::default())?.unwrap_or(*pose))
    }
}

/// `image` resized so that its longer side is `longest` pixels.
pub fn resized(image: &Mat, longest: i32) -> Result<Mat, WorkcellError> {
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
fn inner_rect(map: &CellMap, area: &TableRect, frame_size: [i32; 2]) -> Result<Rect, WorkcellError> {
    let [tl, tr, br, bl] = area.corners().map(|p| map.pixel_of_table(p));
    let (tl, tr, br, bl) = (tl?, tr?, br?, bl?);
    let left = tl.x.max(bl.x).ceil().max(0.0) as i32;
    let right = (tr.x.min(br.x).floor() as i32).min(frame_size[0]);
    let top = tl.y.max(tr.y).ceil().max(0.0) as i32;
    let bottom = (bl.y.min(br.y).floor() as i32).min(frame_size[1]);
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
    let b = map.table_of_pixel(centre + Vector2::new(step, 0.0))?;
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
