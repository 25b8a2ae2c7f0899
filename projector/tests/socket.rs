//! The overlay socket of the windowed projector under Xvfb: mode 0600, hello first, every
//! message answered (after it is on screen, or with the reason it was refused), a second
//! console refused, and a restarted conversation served again.

use folio_core::overlay::{Emphasis, Frame, Item, Message, Reply, Scene, Shape, Style, Update};
use folio_core::overlay_client::OverlayClient;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::UnixStream;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

struct Projector {
    child: Child,
    pid_file: std::path::PathBuf,
}

impl Drop for Projector {
    fn drop(&mut self) {
        if let Ok(pid) = std::fs::read_to_string(&self.pid_file) {
            let _ = Command::new("kill").arg(pid.trim()).status();
        }
        let _ = self.child.wait();
    }
}

fn outline(id: &str, dx: f64) -> Item {
    Item {
        id: id.into(),
        shape: Shape::Polygon {
            points: vec![[100.0 + dx, 100.0], [300.0 + dx, 120.0], [250.0 + dx, 260.0]],
            closed: true,
        },
        frame: Frame::Projector,
        style: Style::default(),
        emphasis: Emphasis::Normal,
    }
}

fn raw_exchange(stream: &mut UnixStream, reader: &mut BufReader<UnixStream>, line: &str) -> Reply {
    stream.write_all(line.as_bytes()).unwrap();
    let mut answer = String::new();
    reader.read_line(&mut answer).unwrap();
    serde_json::from_str(&answer).unwrap()
}

#[test]
fn the_socket_serves_one_console_and_refuses_bad_messages() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("projector.sock");
    let runtime = dir.path().join("xdg");
    std::fs::create_dir(&runtime).unwrap();
    std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    let pid_file = dir.path().join("pid");
    let script = format!(
        "{} --socket {} & echo $! > {}; wait",
        env!("CARGO_BIN_EXE_folio-projector"),
        socket.display(),
        pid_file.display()
    );
    let child = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 800x600x24", "sh", "-c", &script])
        .env("XDG_RUNTIME_DIR", &runtime)
        .spawn()
        .expect("xvfb-run (Debian package xvfb; scripts/setup.sh installs it)");
    let _projector = Projector { child, pid_file };
    let deadline = Instant::now() + Duration::from_secs(30);
    while !socket.exists() {
        assert!(Instant::now() < deadline, "the projector never opened its socket");
        std::thread::sleep(Duration::from_millis(100));
    }
    let mode = std::fs::metadata(&socket).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600, "socket mode {mode:o}");

    // A raw client: hello first, then bad messages are refused and the connection stays usable.
    let mut first = UnixStream::connect(&socket).unwrap();
    let mut first_reader = BufReader::new(first.try_clone().unwrap());
    let scene_line = format!(
        "{}\n",
        serde_json::to_string(&Message::Scene(Scene::default())).unwrap()
    );
    let reply = raw_exchange(&mut first, &mut first_reader, &scene_line);
    assert!(
        matches!(&reply, Reply::Error { message } if message.contains("hello")),
        "{reply:?}"
    );
    let reply = raw_exchange(
        &mut first,
        &mut first_reader,
        "{\"type\": \"hello\", \"protocol\": 1, \"client\": \"test\"}\n",
    );
    assert_eq!(reply, Reply::Ok);
    let reply = raw_exchange(&mut first, &mut first_reader, "{\"type\": \"scene\", \"items\": [\n");
    assert!(
        matches!(&reply, Reply::Error { message } if message.contains("malformed")),
        "{reply:?}"
    );
    let bad_update = "{\"type\": \"update\", \"upsert\": [{\"id\": \"a\", \"shape\": {\"kind\": \"arrow\", \"from\": [0, 0], \"to\": [1e300, 0]}}]}\n";
    let reply = raw_exchange(&mut first, &mut first_reader, bad_update);
    assert!(
        matches!(&reply, Reply::Error { message } if message.contains("item 'a'")),
        "{reply:?}"
    );
    let reply = raw_exchange(&mut first, &mut first_reader, &scene_line);
    assert_eq!(reply, Reply::Ok, "the connection still works after refused messages");

    // A second console while the first is connected is told the projector is busy.
    let second = UnixStream::connect(&socket).unwrap();
    let mut answer = String::new();
    BufReader::new(second).read_line(&mut answer).unwrap();
    assert_eq!(serde_json::from_str::<Reply>(&answer).unwrap(), Reply::Busy);

    // The first goes away; a new console is served, scene and updates alike.
    drop(first_reader);
    drop(first);
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut client = loop {
        match OverlayClient::connect(&socket, "console") {
            Ok(client) => break client,
            Err(error) => {
                assert!(Instant::now() < deadline, "never served again: {error}");
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    };
    let scene = Scene {
        items: vec![outline("target", 0.0)],
        ..Scene::default()
    };
    assert_eq!(client.send(&Message::Scene(scene)).unwrap(), Reply::Ok);
    for step in 0..20 {
        let update = Update {
            upsert: vec![outline("target", f64::from(step) * 5.0)],
            ..Update::default()
        };
        assert_eq!(client.send(&Message::Update(update)).unwrap(), Reply::Ok);
    }
    let missing = Update {
        upsert: vec![Item {
            frame: Frame::Camera,
            ..outline("camera-item", 0.0)
        }],
        ..Update::default()
    };
    let reply = client.send(&Message::Update(missing)).unwrap();
    assert!(
        matches!(&reply, Reply::Error { message } if message.contains("projector_h_camera")),
        "{reply:?}"
    );
}
