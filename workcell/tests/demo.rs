//! Short demos on the virtual workcell, scored against the world's truth: the robot's
//! placements, and a person's placements as the camera check measures them.

use folio_core::job::{CancelToken, Progress};
use folio_eval::damage::DamageLevel;
use folio_workcell::demo::{run_demo, DemoSettings, Mode, CORRECT_DEG, CORRECT_MM};
use std::path::PathBuf;

fn settings(mode: Mode) -> DemoSettings {
    DemoSettings {
        template: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/references/handwritten/letter-1882.jpg"),
        fragments: 3,
        seed: 1,
        damage: DamageLevel::Medium,
        mode,
        method: folio_vision::DEFAULT_METHOD.into(),
        time_scale: 20.0,
        threads: 2,
    }
}

#[test]
fn the_robot_puts_three_damaged_fragments_where_they_belong() {
    let out = tempfile::tempdir().unwrap();
    let outcome = run_demo(
        &settings(Mode::Automatic),
        out.path(),
        &Progress::silent(),
        &CancelToken::new(),
    )
    .unwrap();
    assert_eq!((outcome.segmented, outcome.located), (3, 3), "{outcome:?}");
    assert_eq!(outcome.placed_correctly, 3, "{:#?}", outcome.placements);
    for placement in &outcome.placements {
        assert!(placement.true_error.within(CORRECT_MM, CORRECT_DEG), "{placement:?}");
        let measured = placement.record.error.expect("the camera measured every placement");
        assert!(measured.within(CORRECT_MM, CORRECT_DEG), "{placement:?}");
    }
    for picture in [
        "camera-start.png",
        "camera-reconstruction.png",
        "assembly.png",
        "projector-01.png",
    ] {
        let image = opencv::imgcodecs::imread(out.path().join(picture), opencv::imgcodecs::IMREAD_UNCHANGED).unwrap();
        assert!(opencv::prelude::MatTraitConst::cols(&image) > 100, "{picture}");
    }
    folio_core::CalibrationFile::load(&out.path().join("calibration.json")).unwrap();
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("placements.json")).unwrap()).unwrap();
    assert_eq!(written["placements"].as_array().unwrap().len(), 3);
}

#[test]
fn the_camera_check_measures_a_persons_placements_as_the_truth_has_them() {
    let out = tempfile::tempdir().unwrap();
    let outcome = run_demo(
        &settings(Mode::Manual),
        out.path(),
        &Progress::silent(),
        &CancelToken::new(),
    )
    .unwrap();
    assert_eq!(outcome.placements.len(), 3, "{outcome:?}");
    let mut off = 0;
    for placement in &outcome.placements {
        let measured = placement.record.error.expect("the camera measured every placement");
        let truth = placement.true_error;
        assert!((measured.distance_mm - truth.distance_mm).abs() <= 0.3, "{placement:?}");
        // The angle comes from two points 60 px apart, so it is the coarser of the two.
        assert!((measured.angle_deg - truth.angle_deg).abs() <= 0.75, "{placement:?}");
        off += usize::from(!truth.within(0.2, 0.2));
    }
    assert!(
        off > 0,
        "a person's hand is not as exact as the robot: {:#?}",
        outcome.placements
    );
}
