//! The calibration chain in simulation, from rendered images only, against the world's truth:
//! the targets of the workcell issue; and a camera lost half-way.

mod common;

use folio_core::job::{CancelToken, Progress};
use folio_core::overlay_client::OverlayClient;
use folio_vision::frame_source::FrameSource;
use folio_vision::VisionError;
use folio_workcell::calibrate::calibrate_cell;
use folio_workcell::camera_source::WorkcellCamera;
use folio_workcell::layout::CellLayout;
use folio_workcell::projector_link::{projector_binary, HeadlessProjector};
use folio_workcell::world::World;
use opencv::core::Mat;

/// A camera that is unplugged after `left` frames.
struct LostAfter<'a> {
    camera: WorkcellCamera<'a>,
    left: usize,
}

impl FrameSource for LostAfter<'_> {
    fn describe(&self) -> String {
        self.camera.describe()
    }

    fn grab(&mut self) -> Result<Option<Mat>, VisionError> {
        if self.left == 0 {
            return Err(VisionError::FrameSource {
                source_name: self.describe(),
                problem: "the camera was unplugged".into(),
            });
        }
        self.left -= 1;
        self.camera.grab()
    }
}

#[test]
fn the_calibrated_cell_matches_the_truth() {
    let settings = common::blank_page_world(3, 4, 10.0);
    let world = World::start(CellLayout::standard().unwrap(), &settings).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let projector = HeadlessProjector::start(&projector_binary().unwrap(), dir.path(), [1920, 1080]).unwrap();
    let mut overlay = OverlayClient::connect(projector.socket(), "calibration test").unwrap();
    let frames = projector.frame_file().to_owned();
    // A camera lost after six frames stops the calibration with its reason; nothing is lost,
    // and the same cell calibrates with a working camera afterwards.
    let mut failing = LostAfter {
        camera: WorkcellCamera::new(&world, frames.clone(), 1),
        left: 6,
    };
    let error = calibrate_cell(
        &world,
        &mut failing,
        &mut overlay,
        &Progress::silent(),
        &CancelToken::new(),
    )
    .unwrap_err()
    .to_string();
    assert!(error.contains("camera") && error.contains("unplugged"), "{error}");
    let mut camera = WorkcellCamera::new(&world, frames, 2);
    let run = calibrate_cell(
        &world,
        &mut camera,
        &mut overlay,
        &Progress::silent(),
        &CancelToken::new(),
    )
    .unwrap();
    let check = run.check;
    assert!(check.views_used >= 15, "{check:?}");
    assert!(check.reprojection_rms_px <= 0.3, "{check:?}");
    assert!(check.focal_error_pct <= 0.5, "{check:?}");
    assert!(check.projector_max_px <= 0.5, "{check:?}");
    assert!(check.base_t_cam_mm <= 0.5 && check.base_t_cam_deg <= 0.1, "{check:?}");
    assert!(check.table_plane_max_mm <= 0.2, "{check:?}");
    assert!(check.table_frame_max_mm <= 0.3, "{check:?}");
    let file = run.file;
    file.validate().unwrap();
    assert!(file.camera.is_some() && file.table.is_some() && file.projector.is_some() && file.robot.is_some());
}
