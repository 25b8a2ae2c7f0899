//! The console's end-to-end harness: a `folio-workcell` process on free ports, and `folio`
//! run in a tmux session of its own (a private tmux server per test), driven by keys and
//! watched through its screen, its log file and its store, as an operator and an auditor
//! would watch it.

use folio::session::store::{SessionState, SessionStore};
use folio_workcell::cell_protocol::CellTruth;
use folio_workcell::pipeline::HandMove;
use folio_workcell::remote_cell::RemoteCell;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The folder the test binaries and the other packages' binaries are built into.
fn bin_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_folio"))
        .parent()
        .expect("folio is in a folder")
        .to_owned()
}

/// `folio-workcell` and `folio-projector`, built if this test run has not built them (a
/// `cargo test -p folio` alone does not).
fn cell_binaries() -> PathBuf {
    let dir = bin_dir();
    if !dir.join("folio-workcell").is_file() || !dir.join("folio-projector").is_file() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .args(["build", "-p", "folio-workcell", "-p", "folio-projector"])
            .status()
            .expect("run cargo build");
        assert!(status.success(), "building folio-workcell and folio-projector failed");
    }
    dir.join("folio-workcell")
}

/// A running `folio-workcell`, killed when the test ends however it ends.
pub struct CellProcess {
    /// The process.
    pub child: Child,
    /// Its cell port.
    pub cell: SocketAddr,
    /// Its robot's ports.
    pub dashboard: SocketAddr,
    /// Secondary interface.
    pub secondary: SocketAddr,
    /// RTDE.
    pub rtde: SocketAddr,
    /// Its projector's socket.
    pub socket: PathBuf,
}

impl Drop for CellProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The handwritten letter, the page the tests tear.
pub fn template() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/references/handwritten/letter-1882.jpg")
}

/// `folio-workcell` with `pieces` pieces of the letter (seed `seed`), the robot at 10×, on
/// free ports, its projector's socket in `dir`.
pub fn start_cell(dir: &Path, pieces: usize, seed: u64) -> CellProcess {
    let socket = dir.join("projector.sock");
    let config = dir.join("cell.toml");
    let template = template();
    std::fs::write(
        &config,
        format!(
            "[page]\ntemplate = {template:?}\nfragments = {pieces}\nseed = {seed}\n\n[robot]\ndashboard_port = 0\nsecondary_port = 0\nrtde_port = 0\ntime_scale = 10.0\n\n[cell]\nlisten = \"127.0.0.1:0\"\n\n[projector]\nsocket = {socket:?}\n"
        ),
    )
    .unwrap();
    let mut child = Command::new(cell_binaries())
        .arg("--config")
        .arg(&config)
        .env("RUST_LOG", "error")
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let ready: serde_json::Value = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{line:?}: {e}"));
    let address = |key: &str| -> SocketAddr { ready[key].as_str().unwrap().parse().unwrap() };
    CellProcess {
        cell: address("cell"),
        dashboard: address("dashboard"),
        secondary: address("secondary"),
        rtde: address("rtde"),
        socket,
        child,
    }
}

/// `folio` in tmux, on a configuration pointing at `cell`, its workspace in `dir`.
pub struct Console {
    server: String,
    config: PathBuf,
    xdg: PathBuf,
    /// The workspace: store, log, calibration, exports.
    pub workspace: PathBuf,
    /// How much of the log file the test has read.
    seen: usize,
}

impl Console {
    /// Writes the console's configuration for `cell` into `dir`; nothing runs yet.
    pub fn configure(dir: &Path, cell: &CellProcess, mode: &str) -> Self {
        Self::configure_apart(dir, cell, cell, cell.dashboard.port(), mode)
    }

    /// [`Self::configure`] with the camera of `camera`'s cell, the projector of
    /// `projector`'s, and the robot's dashboard at `dashboard_port` on loopback.
    pub fn configure_apart(
        dir: &Path,
        camera: &CellProcess,
        projector: &CellProcess,
        dashboard_port: u16,
        mode: &str,
    ) -> Self {
        let cell = camera;
        let workspace = dir.join("workspace");
        let config = dir.join("session.toml");
        std::fs::write(
            &config,
            format!(
                "[camera]\nsource = \"workcell\"\naddress = \"{}\"\n\n[robot]\nhost = \"127.0.0.1\"\ndashboard_port = {}\nsecondary_port = {}\nrtde_port = {}\n\n[projector]\nsocket = {:?}\n\n[session]\ntemplates = [{:?}]\nmode = \"{mode}\"\nworkspace = {workspace:?}\n",
                cell.cell,
                dashboard_port,
                cell.secondary.port(),
                cell.rtde.port(),
                projector.socket,
                template(),
            ),
        )
        .unwrap();
        let xdg = dir.join("xdg");
        std::fs::create_dir_all(&xdg).unwrap();
        Self {
            server: format!(
                "folio-test-{}-{}",
                std::process::id(),
                dir.file_name().unwrap().to_string_lossy()
            ),
            config,
            xdg,
            workspace,
            seen: 0,
        }
    }

    fn tmux(&self, args: &[&str]) -> std::process::Output {
        Command::new("tmux")
            .args(["-L", &self.server])
            .args(args)
            .output()
            .expect("run tmux (scripts/setup.sh installs it)")
    }

    /// Starts the console in a fresh tmux session of 100 × 30.
    pub fn start(&mut self) {
        let command = format!(
            "exec {} --config {}",
            env!("CARGO_BIN_EXE_folio"),
            self.config.display()
        );
        let xdg = format!("XDG_CONFIG_HOME={}", self.xdg.display());
        let out = self.tmux(&[
            "new-session",
            "-d",
            "-s",
            "folio",
            "-x",
            "100",
            "-y",
            "30",
            "-e",
            &xdg,
            "-e",
            "RUST_LOG=info",
            &command,
        ]);
        assert!(out.status.success(), "tmux: {}", String::from_utf8_lossy(&out.stderr));
    }

    /// Types `keys` (tmux key names: `Enter`, `Space`, `a`, ...).
    pub fn keys(&self, keys: &[&str]) {
        for key in keys {
            let out = self.tmux(&["send-keys", "-t", "folio", key]);
            assert!(
                out.status.success(),
                "send-keys {key}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            std::thread::sleep(Duration::from_millis(150));
        }
    }

    /// Waits until the console shows no job under way.
    pub fn wait_idle(&self) {
        self.wait_screen("│ idle", Duration::from_secs(60));
    }

    /// Selects fragment `k` by typing its number, once no job runs.
    pub fn select(&self, k: usize) {
        self.wait_idle();
        // Digits typed apart from earlier ones start a new number.
        std::thread::sleep(Duration::from_millis(1300));
        let digits: Vec<String> = k.to_string().chars().map(String::from).collect();
        let keys: Vec<&str> = digits.iter().map(String::as_str).collect();
        self.keys(&keys);
    }

    /// What the terminal shows.
    pub fn screen(&self) -> String {
        String::from_utf8_lossy(&self.tmux(&["capture-pane", "-p", "-t", "folio"]).stdout).into_owned()
    }

    /// Waits until the screen shows `needle`, and returns it.
    pub fn wait_screen(&self, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let screen = self.screen();
            if screen.contains(needle) {
                return screen;
            }
            assert!(
                Instant::now() < deadline,
                "no {needle:?} on the screen after {timeout:?}:\n{screen}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The console's pid (the pane runs it directly).
    pub fn pid(&self) -> Option<u32> {
        let out = self.tmux(&["list-panes", "-t", "folio", "-F", "#{pane_pid}"]);
        String::from_utf8_lossy(&out.stdout).trim().parse().ok()
    }

    /// Kills the console with SIGKILL and waits until it is gone.
    pub fn kill9(&self) {
        let pid = self.pid().expect("the console runs");
        let status = Command::new("kill").args(["-9", &pid.to_string()]).status().unwrap();
        assert!(status.success());
        let deadline = Instant::now() + Duration::from_secs(10);
        while Path::new(&format!("/proc/{pid}")).exists() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(50));
        }
        // The pane's session ends with its process.
        let _ = self.tmux(&["kill-server"]);
    }

    /// Waits until the log file (past what was read) has a line containing `needle`, and
    /// returns it; fails with the screen and the log's tail after `timeout`.
    pub fn wait_log(&mut self, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let log = std::fs::read_to_string(self.workspace.join("folio.log")).unwrap_or_default();
            if let Some(at) = log.get(self.seen..).and_then(|rest| rest.find(needle)) {
                let start = self.seen + at;
                let end = log[start..].find('\n').map_or(log.len(), |n| start + n);
                let line_start = log[..start].rfind('\n').map_or(0, |n| n + 1);
                self.seen = end;
                return log[line_start..end].to_owned();
            }
            if Instant::now() > deadline {
                let tail: String = log
                    .lines()
                    .rev()
                    .take(15)
                    .collect::<Vec<_>>()
                    .into_iter()
                    .rev()
                    .collect::<Vec<_>>()
                    .join("\n");
                panic!(
                    "no {needle:?} in the log after {timeout:?}\nscreen:\n{}\nlog tail:\n{tail}",
                    self.screen()
                );
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The store's open session, read beside the running console.
    pub fn session(&self) -> SessionState {
        let store = SessionStore::open(&self.workspace.join("folio.db")).unwrap();
        let id = store.latest_open().unwrap().expect("an open session");
        store.load(id).unwrap()
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        let _ = self.tmux(&["kill-server"]);
    }
}

/// The numbers of a guidance log line: where the fragment lies and where it goes.
pub fn guidance_move(line: &str) -> HandMove {
    let numbers: Vec<f64> = line
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter_map(|word| word.parse().ok())
        .collect();
    // "... fragment K: fragment K lies at (x, y) mm; its target is (x, y) mm, turned t deg"
    let n = numbers.len();
    assert!(n >= 5, "no move in {line:?}");
    let [x0, y0, x1, y1, turn] = [
        numbers[n - 5],
        numbers[n - 4],
        numbers[n - 3],
        numbers[n - 2],
        numbers[n - 1],
    ];
    HandMove {
        from_m: [x0 * 1e-3, y0 * 1e-3],
        to_m: [x1 * 1e-3, y1 * 1e-3],
        turn_rad: turn.to_radians(),
    }
}

/// The world's truth, from the cell port.
pub fn truth(cell: &CellProcess) -> CellTruth {
    RemoteCell::new(cell.cell).truth().unwrap()
}
