//! The console in tmux when the cell misbehaves: a robot that cannot be reached, a camera
//! that stops sending (its cell killed), and a projector that dies. Each gets a clear line in
//! the log pane and the device's pane; the session stays open with nothing lost, and the
//! console still answers its keys.

#[allow(dead_code)]
mod common;

use common::tmux_cell::{start_cell, Console};
use std::net::TcpListener;
use std::time::Duration;

/// The pids of the `folio-projector` children of `parent`.
fn projector_children(parent: u32) -> Vec<u32> {
    std::fs::read_to_string(format!("/proc/{parent}/task/{parent}/children"))
        .unwrap_or_default()
        .split_whitespace()
        .filter_map(|pid| pid.parse().ok())
        .filter(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/comm")).is_ok_and(|name| name.trim() == "folio-projector")
        })
        .collect()
}

#[test]
fn an_unreachable_robot_a_dead_camera_and_a_dead_projector_are_said_and_nothing_is_lost() {
    let dir = tempfile::tempdir().unwrap();
    let projecting = start_cell(dir.path(), 3, 5);
    let camera_dir = dir.path().join("camera-cell");
    std::fs::create_dir_all(&camera_dir).unwrap();
    let mut filming = start_cell(&camera_dir, 3, 5);
    let closed = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut console = Console::configure_apart(dir.path(), &filming, &projecting, closed, "manual");
    console.start();
    console.wait_log("session 1 open", Duration::from_secs(60));
    console.wait_screen("DOWN", Duration::from_secs(30));

    // No robot: calibration is refused before anything moves, and says why.
    console.wait_idle();
    console.keys(&["c", "y"]);
    let refused = console.wait_log("calibration failed", Duration::from_secs(60));
    assert!(refused.contains("is not reachable"), "{refused}");
    console.wait_idle();
    console.keys(&["r"]);
    console.wait_log("no fragment is selected", Duration::from_secs(10));

    // The camera's cell is killed: the detection says the camera failed.
    filming.child.kill().unwrap();
    filming.child.wait().unwrap();
    console.keys(&["d"]);
    let lost = console.wait_log("detection failed", Duration::from_secs(120));
    assert!(lost.contains("the camera"), "{lost}");
    console.wait_screen("camera DOWN", Duration::from_secs(10));

    // The projector dies: the next detection says so, and its pane shows it down.
    for pid in projector_children(projecting.child.id()) {
        std::process::Command::new("kill")
            .args(["-9", &pid.to_string()])
            .status()
            .unwrap();
    }
    console.wait_idle();
    console.keys(&["d"]);
    let dark = console.wait_log("detection failed", Duration::from_secs(60));
    assert!(dark.contains("projector"), "{dark}");

    // The session is as it was, and the console still answers.
    let state = console.session();
    assert_eq!(state.summary.id, 1);
    assert!(state.placements.is_empty());
    console.wait_idle();
    console.keys(&["?"]);
    console.wait_screen("Keys (? or Esc closes)", Duration::from_secs(10));
    console.keys(&["Escape", "q"]);
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while console.pid().is_some() {
        assert!(std::time::Instant::now() < deadline, "q did not quit");
        std::thread::sleep(Duration::from_millis(100));
    }
}
