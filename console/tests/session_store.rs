//! The session store on real SQLite files: a session's life, resuming after a stop, export,
//! and files that are not a store.

use folio::session::store::{
    DecisionKind, PlacementStatus, SessionMode, SessionStore, StoredPose, INTERRUPTED_BY_STOP,
};
use folio_core::calibration::CalibrationFile;
use folio_core::fragment::{FragmentRecord, Outline};
use folio_core::placement::{PlacedBy, PlacementError, PlacementRecord, TableTarget};
use folio_core::Similarity2;
use opencv::core::Mat;
use opencv::prelude::*;

fn fragment(index: usize) -> FragmentRecord {
    let x = 100 * index as i32;
    FragmentRecord {
        index,
        outline: Outline {
            outer: vec![[x, 10], [x + 60, 12], [x + 55, 70], [x + 3, 66]],
            holes: vec![],
        },
        centroid: [f64::from(x) + 30.0, 40.0],
        bbox: [x, 10, 61, 61],
        area_px: 3400,
        source: "camera frame 3".into(),
    }
}

fn placement(fragment: usize) -> PlacementRecord {
    PlacementRecord {
        fragment,
        template_t_frame: Similarity2::new(1.9, 0.3, 12.0 * fragment as f64, -4.0),
        target: TableTarget {
            centre_m: [0.41 + 0.01 * fragment as f64, 0.12],
            yaw_rad: 0.3,
        },
        placed_by: PlacedBy::Robot,
        error: None,
    }
}

fn pose(score: f64) -> StoredPose {
    StoredPose {
        template: "letter-1882.jpg".into(),
        template_t_frame: Similarity2::new(1.9, 0.3, 5.0, 6.0),
        score,
        method: "cascade-aliked".into(),
    }
}

#[test]
fn a_session_is_kept_change_by_change_and_reads_back_after_reopening() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("folio.db");
    let mut store = SessionStore::open(&path).unwrap();
    let calibration = CalibrationFile::default();
    let session = store
        .create_session(&["letter-1882.jpg".into()], SessionMode::Manual, Some(&calibration))
        .unwrap();
    assert_eq!(store.latest_open().unwrap(), Some(session));
    store
        .set_fragments(session, &[fragment(1), fragment(2), fragment(3)])
        .unwrap();
    store.set_pose(session, 1, &pose(0.81)).unwrap();
    store.set_pose(session, 2, &pose(0.64)).unwrap();
    let first = store.begin_placement(session, &placement(1)).unwrap();
    let refused = store.begin_placement(session, &placement(2)).unwrap_err().to_string();
    assert!(
        refused.contains(&format!("placement {first} is still under way")),
        "{refused}"
    );
    let measured = PlacementError {
        distance_mm: 0.4,
        angle_deg: -0.3,
    };
    store.finish_placement(first, Some(measured)).unwrap();
    let twice = store.finish_placement(first, None).unwrap_err().to_string();
    assert!(twice.contains("is placed, not in_progress"), "{twice}");
    let second = store.begin_placement(session, &placement(2)).unwrap();
    store.interrupt_placement(second, "stop key").unwrap();
    store
        .record_decision(session, Some(3), DecisionKind::Skip, "not located")
        .unwrap();
    store.set_mode(session, SessionMode::Automatic).unwrap();
    store.undo_placement(first, "put back by hand").unwrap();
    let state = store.load(session).unwrap();
    drop(store);

    let store = SessionStore::open(&path).unwrap();
    let again = store.load(session).unwrap();
    assert_eq!(again, state, "what was committed reads back after reopening");
    assert_eq!(again.summary.mode, SessionMode::Automatic);
    assert_eq!(again.calibration, Some(calibration));
    assert_eq!(again.fragments, vec![fragment(1), fragment(2), fragment(3)]);
    assert_eq!(again.poses.len(), 2);
    assert_eq!(again.poses[&2].score, 0.64);
    let statuses: Vec<_> = again.placements.iter().map(|p| p.status).collect();
    assert_eq!(statuses, vec![PlacementStatus::Undone, PlacementStatus::Interrupted]);
    assert_eq!(again.placements[0].record.error, Some(measured));
    assert_eq!(again.placements[1].note.as_deref(), Some("stop key"));
    let kinds: Vec<_> = again.decisions.iter().map(|d| d.kind).collect();
    assert_eq!(kinds, vec![DecisionKind::Skip, DecisionKind::Mode, DecisionKind::Undo]);
    assert!(again.placed().is_empty());
}

#[test]
fn a_placement_left_under_way_is_reported_interrupted_on_resume_never_finished() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("folio.db");
    let (session, placed, under_way) = {
        let mut store = SessionStore::open(&path).unwrap();
        let session = store
            .create_session(&["t.png".into()], SessionMode::Automatic, None)
            .unwrap();
        store.set_fragments(session, &[fragment(1), fragment(2)]).unwrap();
        let placed = store.begin_placement(session, &placement(1)).unwrap();
        store.finish_placement(placed, None).unwrap();
        let under_way = store.begin_placement(session, &placement(2)).unwrap();
        (session, placed, under_way)
    };
    let mut store = SessionStore::open(&path).unwrap();
    let (state, interrupted) = store.resume(session).unwrap();
    assert_eq!(interrupted.len(), 1);
    assert_eq!(interrupted[0].id, under_way);
    assert_eq!(interrupted[0].status, PlacementStatus::Interrupted);
    assert_eq!(interrupted[0].note.as_deref(), Some(INTERRUPTED_BY_STOP));
    assert_eq!(state.placed(), vec![1]);
    assert_eq!(state.placements[0].id, placed);
    let late = store.finish_placement(under_way, None).unwrap_err().to_string();
    assert!(
        late.contains("is interrupted"),
        "an interrupted placement is never finished: {late}"
    );
    let (_, none) = store.resume(session).unwrap();
    assert!(none.is_empty(), "reported once");
    store.finish_session(session).unwrap();
    assert_eq!(store.latest_open().unwrap(), None);
    let closed = store.set_fragments(session, &[]).unwrap_err().to_string();
    assert!(closed.contains("was finished"), "{closed}");
}

/// A BGRA cut-out of `template` at (`x`, `y`), `w` × `h`, as PNG bytes.
fn cutout_png(template: &Mat, x: i32, y: i32, w: i32, h: i32) -> Vec<u8> {
    let crop = Mat::roi(template, opencv::core::Rect::new(x, y, w, h))
        .unwrap()
        .try_clone()
        .unwrap();
    let mut bgra = Mat::default();
    opencv::imgproc::cvt_color_def(&crop, &mut bgra, opencv::imgproc::COLOR_BGR2BGRA).unwrap();
    let mut png = opencv::core::Vector::<u8>::new();
    assert!(opencv::imgcodecs::imencode(".png", &bgra, &mut png, &opencv::core::Vector::new()).unwrap());
    png.to_vec()
}

#[test]
fn an_export_writes_the_placements_the_calibration_and_the_assembled_image() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = SessionStore::open(&dir.path().join("folio.db")).unwrap();
    let calibration = CalibrationFile::default();
    let session = store
        .create_session(&["t.png".into()], SessionMode::Manual, Some(&calibration))
        .unwrap();
    store.set_fragments(session, &[fragment(1), fragment(2)]).unwrap();
    // Fragment 1 is the template's (300, 200) 61 × 61 square; fragment 2 has no cut-out.
    let template_path = format!(
        "{}/../data/references/handwritten/letter-1882.jpg",
        env!("CARGO_MANIFEST_DIR")
    );
    let template = opencv::imgcodecs::imread(&template_path, opencv::imgcodecs::IMREAD_COLOR).unwrap();
    store
        .set_cutout(session, 1, &cutout_png(&template, 300, 200, 61, 61))
        .unwrap();
    let frame_t_cutout = fragment(1).frame_t_cutout();
    let template_t_frame = Similarity2::translation(300.0, 200.0).then_after(&frame_t_cutout.inverse());
    let located = StoredPose {
        template_t_frame,
        ..pose(0.9)
    };
    store.set_pose(session, 1, &located).unwrap();
    store.set_pose(session, 2, &pose(0.7)).unwrap();
    let missing = store.set_cutout(session, 9, &[1, 2, 3]).unwrap_err().to_string();
    assert!(missing.contains("no fragment 9"), "{missing}");
    for k in [1, 2] {
        let id = store.begin_placement(session, &placement(k)).unwrap();
        let error = PlacementError {
            distance_mm: 0.25 * k as f64,
            angle_deg: 0.5,
        };
        store.finish_placement(id, Some(error)).unwrap();
    }
    let out = dir.path().join("export");
    let files = store.export(session, &out, Some(&template)).unwrap();
    assert_eq!(files.len(), 4);
    let assembly = opencv::imgcodecs::imread(
        out.join("assembly.png").to_str().unwrap(),
        opencv::imgcodecs::IMREAD_COLOR,
    )
    .unwrap();
    let at = |image: &Mat, x: i32, y: i32| *image.at_2d::<opencv::core::Vec3b>(y, x).unwrap();
    for (x, y) in [(310, 210), (350, 250)] {
        let (placed, page) = (at(&assembly, x, y), at(&template, x, y));
        assert!(
            (0..3).all(|c| placed[c].abs_diff(page[c]) <= 2),
            "the placed piece shows the page at ({x}, {y})"
        );
    }
    let faded = at(&assembly, 100, 100);
    assert!(
        (0..3).all(|c| faded[c] >= 160),
        "elsewhere the template is faded: {faded:?}"
    );
    let csv = std::fs::read_to_string(out.join("placements.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 3, "{csv}");
    assert!(rows[0].starts_with("placement,fragment,status"));
    assert!(
        rows[2].contains(",2,placed,robot,0.430000,0.120000,17.189,0.500,0.500,"),
        "{}",
        rows[2]
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("placements.json")).unwrap()).unwrap();
    assert_eq!(json.as_array().unwrap().len(), 2);
    assert_eq!(json[1]["record"]["error"]["distance_mm"], 0.5);
    assert_eq!(
        CalibrationFile::load(&out.join("calibration.json")).unwrap(),
        calibration
    );
}

#[test]
fn files_that_are_not_a_session_store_are_refused_by_name_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.db");
    std::fs::write(&text, "these are my notes, not a database\n".repeat(40)).unwrap();
    let error = SessionStore::open(&text).err().unwrap().to_string();
    assert!(
        error.contains("notes.db") && error.contains("not a readable SQLite database"),
        "{error}"
    );
    assert!(std::fs::read_to_string(&text)
        .unwrap()
        .starts_with("these are my notes"));

    let other = dir.path().join("other.db");
    let connection = rusqlite::Connection::open(&other).unwrap();
    connection.execute_batch("CREATE TABLE invoices (id INTEGER);").unwrap();
    drop(connection);
    let error = SessionStore::open(&other).err().unwrap().to_string();
    assert!(error.contains("something else"), "{error}");

    let future = dir.path().join("future.db");
    drop(SessionStore::open(&future).unwrap());
    let connection = rusqlite::Connection::open(&future).unwrap();
    connection.execute_batch("PRAGMA user_version = 7;").unwrap();
    drop(connection);
    let error = SessionStore::open(&future).err().unwrap().to_string();
    assert!(error.contains("schema version is 7"), "{error}");
}

#[test]
fn a_new_detection_keeps_the_placed_fragments_and_the_calibration_can_change() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = SessionStore::open(&dir.path().join("folio.db")).unwrap();
    let session = store
        .create_session(&["t.png".into()], SessionMode::Manual, None)
        .unwrap();
    store
        .set_fragments(session, &[fragment(1), fragment(2), fragment(3)])
        .unwrap();
    for k in 1..=3 {
        store.set_pose(session, k, &pose(0.8)).unwrap();
    }
    let placed = store.begin_placement(session, &placement(1)).unwrap();
    store.finish_placement(placed, None).unwrap();
    let stopped = store.begin_placement(session, &placement(2)).unwrap();
    store.interrupt_placement(stopped, "stopped").unwrap();

    // Fragment 3, never placed, goes; 1 (placed) and 2 (interrupted) stay with their poses.
    store.set_fragments(session, &[fragment(4), fragment(5)]).unwrap();
    let state = store.load(session).unwrap();
    let kept: Vec<usize> = state.fragments.iter().map(|f| f.index).collect();
    assert_eq!(kept, vec![1, 2, 4, 5]);
    assert_eq!(state.poses.keys().copied().collect::<Vec<_>>(), vec![1, 2]);
    let clash = store.set_fragments(session, &[fragment(1)]).unwrap_err().to_string();
    assert!(clash.contains("fragment 1 is placed already"), "{clash}");

    let calibration = CalibrationFile::default();
    store.set_calibration(session, &calibration).unwrap();
    assert_eq!(store.load(session).unwrap().calibration, Some(calibration.clone()));
    let under_way = store.begin_placement(session, &placement(4)).unwrap();
    let refused = store.set_calibration(session, &calibration).unwrap_err().to_string();
    assert!(
        refused.contains(&format!("placement {under_way} is under way")),
        "{refused}"
    );
}
