//! The operator console end to end, as an operator at a terminal runs it: `folio` in tmux
//! against `folio-workcell` (its simulated UR3 and headless `folio-projector`). Calibrate,
//! detect, place three fragments by robot and one by hand, kill the console with SIGKILL in
//! the middle of a robot placement, start it again, find the session intact, finish it, and
//! check the export and the table against the world's truth.

#[allow(dead_code)]
mod common;

use common::tmux_cell::{guidance_move, start_cell, truth, Console};
use folio::session::store::PlacementStatus;
use folio_core::placement::PlacedBy;
use folio_core::Similarity2;
use folio_workcell::remote_cell::RemoteCell;
use nalgebra::Point2;
use std::time::{Duration, Instant};

const CALIBRATION: Duration = Duration::from_secs(240);
const DETECTION: Duration = Duration::from_secs(240);
const PLACEMENT: Duration = Duration::from_secs(180);

/// The placement status of fragment `k`'s last placement.
fn last_status(console: &Console, k: usize) -> Option<(PlacementStatus, PlacedBy)> {
    console
        .session()
        .placements
        .iter()
        .rev()
        .find(|p| p.record.fragment == k)
        .map(|p| (p.status, p.record.placed_by))
}

#[test]
fn a_session_survives_a_kill_during_a_robot_placement_and_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let cell = start_cell(dir.path(), 6, 7);
    let mut console = Console::configure(dir.path(), &cell, "manual");
    console.start();
    console.wait_log("session 1 open", Duration::from_secs(60));
    console.wait_screen("Space STOP", Duration::from_secs(30));

    console.keys(&["c"]);
    console.wait_screen("Confirm", Duration::from_secs(10));
    console.keys(&["y"]);
    console.wait_log("calibration: calibrated from", CALIBRATION);
    console.wait_idle();

    // The person empties the envelope onto the detection area.
    RemoteCell::new(cell.cell).lay_out().unwrap();
    console.keys(&["d"]);
    let detected = console.wait_log("detection: ", DETECTION);
    let located: Vec<usize> = console.session().poses.keys().copied().collect();
    assert!(located.len() >= 5, "{detected}: {located:?}");
    let (robot_first, robot_second, by_hand, killed) = (located[0], located[1], located[2], located[3]);

    for k in [robot_first, robot_second] {
        console.select(k);
        console.keys(&["r"]);
        console.wait_log(&format!("fragment {k} placed by the robot"), PLACEMENT);
    }
    console.select(by_hand);
    console.keys(&["Enter"]);
    let guided = console.wait_log(&format!("guidance of fragment {by_hand}: "), PLACEMENT);
    RemoteCell::new(cell.cell).hand_move(&guidance_move(&guided)).unwrap();
    console.wait_idle();
    console.keys(&["h"]);
    console.wait_log(&format!("fragment {by_hand} placed by hand"), PLACEMENT);
    console.wait_idle();
    console.keys(&["h"]);
    console.wait_log(
        &format!("fragment {by_hand} is placed already"),
        Duration::from_secs(30),
    );

    // The third robot placement is killed as soon as the gripper holds its fragment.
    console.select(killed);
    console.keys(&["r"]);
    let deadline = Instant::now() + PLACEMENT;
    while !truth(&cell).pieces.iter().any(|p| p.height_m > 0.0) {
        assert!(Instant::now() < deadline, "the gripper never held fragment {killed}");
        std::thread::sleep(Duration::from_millis(20));
    }
    console.kill9();

    let state = console.session();
    for k in [robot_first, robot_second] {
        assert_eq!(
            last_status(&console, k),
            Some((PlacementStatus::Placed, PlacedBy::Robot))
        );
    }
    assert_eq!(
        last_status(&console, by_hand),
        Some((PlacementStatus::Placed, PlacedBy::Hand))
    );
    assert_eq!(
        last_status(&console, killed),
        Some((PlacementStatus::InProgress, PlacedBy::Robot))
    );
    assert_eq!(state.fragments.len(), detected_count(&detected));
    // The fragment is on the cup or lies on the felt: never lost.
    let lying: Vec<_> = truth(&cell).pieces.into_iter().filter(|p| p.height_m == 0.0).collect();
    assert!(lying.len() >= 5, "{} of 6 pieces lie on the table", lying.len());

    console.start();
    console.wait_log(
        &format!("fragment {killed}'s placement was interrupted"),
        Duration::from_secs(60),
    );
    console.wait_screen("interrupted", Duration::from_secs(30));
    assert_eq!(
        last_status(&console, killed),
        Some((PlacementStatus::Interrupted, PlacedBy::Robot))
    );
    for k in [robot_first, robot_second, by_hand] {
        assert_eq!(
            last_status(&console, k).map(|s| s.0),
            Some(PlacementStatus::Placed),
            "fragment {k}"
        );
    }

    // Finish: the interrupted fragment goes on from the cup, the rest automatically.
    console.select(killed);
    console.keys(&["r"]);
    console.wait_log(&format!("fragment {killed} placed by the robot"), PLACEMENT);
    console.wait_idle();
    console.keys(&["a"]);
    console.wait_log("automatic placement is for automatic mode", Duration::from_secs(10));
    console.keys(&["m"]);
    console.wait_log("mode is now automatic", Duration::from_secs(30));
    console.wait_screen("· automatic ·", Duration::from_secs(10));
    console.wait_idle();
    console.keys(&["a"]);
    console.keys(&["y"]);
    console.wait_log(" fragments placed", PLACEMENT * 3);
    console.wait_idle();
    console.keys(&["e"]);
    console.wait_log("exported ", Duration::from_secs(120));

    let state = console.session();
    let placed = state.placed();
    assert_eq!(
        placed.len(),
        located.len(),
        "every located fragment is placed: {placed:?}"
    );
    let export = console.workspace.join("export-session-1");
    for file in ["placements.json", "placements.csv", "calibration.json", "assembly.png"] {
        assert!(export.join(file).is_file(), "{file} is exported");
    }
    let exported: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(export.join("placements.json")).unwrap()).unwrap();
    let exported_placed = exported
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["status"] == "placed")
        .count();
    assert_eq!(exported_placed, placed.len(), "{exported}");

    // The pieces in the reconstruction area put the page together: each one's page, as it
    // lies, is the same page within a millimetre and a degree.
    let design = RemoteCell::new(cell.cell).design().unwrap();
    let world = truth(&cell);
    let pages: Vec<Similarity2> = world
        .pieces
        .iter()
        .filter(|p| {
            let centre = p.table_t_piece.apply(Point2::new(p.centroid_px[0], p.centroid_px[1]));
            p.height_m == 0.0 && design.site.reconstruction_area.contains(centre)
        })
        .map(|p| p.table_t_piece.then_after(&p.page_t_piece.inverse()))
        .collect();
    assert_eq!(
        pages.len(),
        placed.len(),
        "one piece in the reconstruction area per placement"
    );
    let middle = Point2::new(f64::from(world.page_px[0]) / 2.0, f64::from(world.page_px[1]) / 2.0);
    let centres: Vec<Point2<f64>> = pages.iter().map(|t| t.apply(middle)).collect();
    for (page, centre) in pages.iter().zip(&centres) {
        let off_mm = (centre - centres[0]).norm() * 1e3;
        let turn_deg = (page.angle_rad() - pages[0].angle_rad()).to_degrees();
        assert!(
            off_mm < 2.0 && turn_deg.abs() < 1.0,
            "a piece lies {off_mm:.2} mm, {turn_deg:.2} deg off the page"
        );
    }

    console.wait_idle();
    console.keys(&["q"]);
    let deadline = Instant::now() + Duration::from_secs(20);
    while console.pid().is_some() {
        assert!(Instant::now() < deadline, "q did not quit");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The number of fragments a detection line reports.
fn detected_count(line: &str) -> usize {
    line.split("detection: ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count in {line:?}"))
}
