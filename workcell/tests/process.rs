//! `folio-workcell` as a process: its robot, projector and cell port reached from outside as
//! a console would reach them, and a clean stop on SIGTERM.

use folio_core::job::{CancelToken, Progress};
use folio_core::overlay::{Message, Scene};
use folio_core::overlay_client::OverlayClient;
use folio_robot::dashboard::DashboardClient;
use folio_robot::motion::arm::CellAddresses;
use folio_vision::frame_source::FrameSource;
use folio_workcell::calibrate::{calibrate, check_against_truth, CellDesign};
use folio_workcell::layout::CellLayout;
use folio_workcell::remote_cell::RemoteCell;
use opencv::core::{self, Mat};
use opencv::prelude::*;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The process, killed when the test ends however it ends.
struct Workcell(Child);

impl Drop for Workcell {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Whether a process with `pid` still runs (or has not been reaped).
fn alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

/// The pids of the `folio-projector` children of `parent`.
fn projector_children(parent: u32) -> Vec<u32> {
    let listed = std::fs::read_to_string(format!("/proc/{parent}/task/{parent}/children")).unwrap_or_default();
    listed
        .split_whitespace()
        .filter_map(|pid| pid.parse().ok())
        .filter(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/comm")).is_ok_and(|name| name.trim() == "folio-projector")
        })
        .collect()
}

fn mean(frame: &Mat) -> f64 {
    let m = core::mean(frame, &core::no_array()).unwrap();
    (m[0] + m[1] + m[2]) / 3.0
}

fn address(ready: &serde_json::Value, key: &str) -> SocketAddr {
    ready[key].as_str().unwrap().parse().unwrap()
}

/// `folio-workcell` on free ports with its projector's socket in `dir`, 3 pieces of the
/// handwritten letter, the robot at 10×; its address line.
fn start_workcell(dir: &Path) -> (Workcell, serde_json::Value) {
    let template = template();
    let socket = dir.join("projector.sock");
    let config = dir.join("cell.toml");
    std::fs::write(
        &config,
        format!(
            "[page]\ntemplate = {template:?}\nfragments = 3\n\n[robot]\ndashboard_port = 0\nsecondary_port = 0\nrtde_port = 0\ntime_scale = 10.0\n\n[cell]\nlisten = \"127.0.0.1:0\"\n\n[projector]\nsocket = {socket:?}\n"
        ),
    )
    .unwrap();
    let mut process = Workcell(
        Command::new(env!("CARGO_BIN_EXE_folio-workcell"))
            .arg("--config")
            .arg(&config)
            .stdout(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut line = String::new();
    BufReader::new(process.0.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let ready: serde_json::Value = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{line:?}: {e}"));
    (process, ready)
}

fn template() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/references/handwritten/letter-1882.jpg")
}

#[test]
fn the_workcell_process_serves_its_robot_projector_and_camera_and_stops_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("projector.sock");
    let (mut process, ready) = start_workcell(dir.path());
    assert_eq!(ready["pieces"], 3);
    assert_eq!(ready["projector_socket"].as_str().unwrap(), socket.to_str().unwrap());

    let mut dashboard = DashboardClient::connect(address(&ready, "dashboard"), Duration::from_secs(5)).unwrap();
    assert!(!dashboard.robot_mode().unwrap().is_empty());

    let mut cell = RemoteCell::new(address(&ready, "cell"));
    assert!(
        cell.truth().unwrap().pieces.is_empty(),
        "the pieces wait in their envelope"
    );
    let refused = cell.hand_place(0, 0.3, 0.2, 0.0).unwrap_err().to_string();
    assert!(refused.contains("envelope"), "{refused}");
    let empty = cell.grab().unwrap().unwrap();
    assert_eq!((empty.cols(), empty.rows(), empty.channels()), (1920, 1080, 3));

    cell.lay_out().unwrap();
    let truth = cell.truth().unwrap();
    assert_eq!(truth.pieces.len(), 3);
    let laid = cell.grab().unwrap().unwrap();
    let mut difference = Mat::default();
    core::absdiff(&empty, &laid, &mut difference).unwrap();
    assert!(mean(&difference) > 1.0, "the camera sees the pieces laid out");

    // A person puts piece 0 down elsewhere: the truth follows, and an off-felt spot is refused.
    let before = truth.pieces[0].table_t_piece;
    let centroid = nalgebra::Point2::new(truth.pieces[0].centroid_px[0], truth.pieces[0].centroid_px[1]);
    let spot = before.apply(centroid) + nalgebra::Vector2::new(0.0, 0.03);
    cell.hand_place(0, spot.x, spot.y, 0.4).unwrap();
    let moved = cell.truth().unwrap().pieces[0].table_t_piece;
    assert!((moved.apply(centroid) - spot).norm() < 1e-9);
    assert!((moved.angle_rad() - 0.4).abs() < 1e-9);
    let refused = cell.hand_place(0, 5.0, 5.0, 0.0).unwrap_err().to_string();
    assert!(refused.contains("not on the felt"), "{refused}");

    // What the projector draws lights the camera's frame.
    let mut overlay = OverlayClient::connect(&socket, "process test").unwrap();
    let white = Scene {
        background: [255, 255, 255, 255],
        ..Scene::default()
    };
    overlay.send(&Message::Scene(white)).unwrap();
    let lit = cell.grab().unwrap().unwrap();
    assert!(
        mean(&lit) > mean(&laid) + 10.0,
        "lit {:.1}, unlit {:.1}",
        mean(&lit),
        mean(&laid)
    );

    // A hostile client is answered and let go; the cell serves the next one.
    let mut hostile = TcpStream::connect(address(&ready, "cell")).unwrap();
    hostile.write_all(b"DANCE\n").unwrap();
    hostile.write_all(&[b'x'; 400]).unwrap();
    let mut reply = String::new();
    hostile.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    hostile.read_to_string(&mut reply).unwrap();
    assert!(
        reply.starts_with("ERR unknown request") && reply.contains("at most 256 bytes"),
        "{reply}"
    );
    assert_eq!(cell.truth().unwrap().pieces.len(), 3);

    let pid = process.0.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let asked = Instant::now();
    let status = loop {
        if let Some(status) = process.0.try_wait().unwrap() {
            break status;
        }
        assert!(
            asked.elapsed() < Duration::from_secs(20),
            "folio-workcell did not stop on SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "{status}");
    assert!(!socket.exists(), "the projector's socket is removed");
    let gone = cell.grab().unwrap_err().to_string();
    assert!(gone.contains(&ready["cell"].as_str().unwrap().to_string()), "{gone}");
}

#[test]
fn the_workcell_process_calibrates_through_its_ports_as_a_console_would() {
    let dir = tempfile::tempdir().unwrap();
    let (process, ready) = start_workcell(dir.path());
    let mut camera = RemoteCell::new(address(&ready, "cell"));
    let mut person = RemoteCell::new(address(&ready, "cell"));
    let design = person.design().unwrap();
    let robot = CellAddresses {
        dashboard: address(&ready, "dashboard"),
        secondary: address(&ready, "secondary"),
        rtde: address(&ready, "rtde"),
    };
    let mut overlay =
        OverlayClient::connect(Path::new(ready["projector_socket"].as_str().unwrap()), "calibration").unwrap();
    let done = calibrate(
        &design,
        robot,
        &mut person,
        &mut camera,
        &mut overlay,
        &Progress::silent(),
        &CancelToken::new(),
    )
    .unwrap();
    let reference = folio_vision::images::read_bgr(&template()).unwrap();
    let truth = CellLayout::standard()
        .unwrap()
        .with_page(reference.cols(), reference.rows());
    assert_eq!(CellDesign::of(&truth), design);
    let check = check_against_truth(&truth, &done.file, done.views_used).unwrap();
    assert!(check.views_used >= 15, "{check:?}");
    assert!(
        check.reprojection_rms_px <= 0.3 && check.focal_error_pct <= 0.5,
        "{check:?}"
    );
    assert!(check.projector_max_px <= 0.5, "{check:?}");
    assert!(check.base_t_cam_mm <= 0.5 && check.base_t_cam_deg <= 0.1, "{check:?}");
    assert!(check.table_plane_max_mm <= 0.2, "{check:?}");

    // Killed outright, the cell takes its projector with it.
    let projectors = projector_children(process.0.id());
    assert_eq!(projectors.len(), 1, "one projector runs under the cell");
    drop(process);
    let killed = Instant::now();
    while projectors.iter().any(|&pid| alive(pid)) {
        assert!(
            killed.elapsed() < Duration::from_secs(10),
            "the projector outlived its cell"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}
