//! `folio-workcell` as a process: its robot, projector and cell port reached from outside as
//! a console would reach them, and a clean stop on SIGTERM.

use folio_core::overlay::{Message, Scene};
use folio_core::overlay_client::OverlayClient;
use folio_robot::dashboard::DashboardClient;
use folio_vision::frame_source::FrameSource;
use folio_workcell::remote_cell::RemoteCell;
use opencv::core::{self, Mat};
use opencv::prelude::*;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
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

fn mean(frame: &Mat) -> f64 {
    let m = core::mean(frame, &core::no_array()).unwrap();
    (m[0] + m[1] + m[2]) / 3.0
}

fn address(ready: &serde_json::Value, key: &str) -> SocketAddr {
    ready[key].as_str().unwrap().parse().unwrap()
}

#[test]
fn the_workcell_process_serves_its_robot_projector_and_camera_and_stops_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let template = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/references/handwritten/letter-1882.jpg");
    let socket = dir.path().join("projector.sock");
    let config = dir.path().join("cell.toml");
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
