//! `folio bench console`: the console's responsiveness. The real event loop, panes and worker
//! run against a `folio-workcell` started for the purpose, drawing into an off-screen
//! terminal, while a script plays an operator: it starts a calibration, a detection and an
//! automatic placement of every fragment, and between them presses a navigation key every
//! 20 ms. Each key's time to the redraw that shows it is measured while a job runs; the
//! summary is one JSON line.

use crate::siblings::sibling;
use anyhow::Context;
use clap::Args;
use folio::config::{CameraConfig, ConsoleConfig, ProjectorConfig, RobotConfig, SessionConfig};
use folio::session::engine::STORE_FILE;
use folio::session::store::{SessionMode, SessionStore};
use folio::tui::images::Images;
use folio::tui::worker::Worker;
use folio::tui::{event_loop, EventSource};
use folio_workcell::remote_cell::RemoteCell;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers};
use ratatui::Terminal;
use serde::Serialize;
use std::collections::VecDeque;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Arguments of `folio bench console`.
#[derive(Args)]
pub struct ConsoleBenchArgs {
    /// Pieces the page is torn into.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=40))]
    pieces: u64,
    /// The off-screen terminal's columns.
    #[arg(long, default_value_t = 160, value_parser = clap::value_parser!(u16).range(80..=400))]
    width: u16,
    /// Its rows.
    #[arg(long, default_value_t = 48, value_parser = clap::value_parser!(u16).range(24..=200))]
    height: u16,
    /// The page.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/references/handwritten/letter-1882.jpg"))]
    template: PathBuf,
}

/// Keys come this often.
const KEY_EVERY: Duration = Duration::from_millis(20);

/// The longest the script waits for one job.
const JOB_LIMIT: Duration = Duration::from_secs(900);

/// What the benchmark found.
#[derive(Debug, Serialize)]
struct ConsoleBench {
    /// Keys measured while a job ran.
    keys: usize,
    /// Median key-to-redraw time, milliseconds.
    p50_ms: f64,
    /// 99th percentile, milliseconds.
    p99_ms: f64,
    /// The slowest, milliseconds.
    max_ms: f64,
    /// The jobs that ran meanwhile.
    jobs: Vec<String>,
    /// Fragments the automatic placement put down.
    placed: usize,
    /// The terminal's size.
    terminal: [u16; 2],
    /// Wall-clock seconds.
    seconds: f64,
}

/// The `folio-workcell` the benchmark runs against, killed at the end.
struct CellChild(Child);

impl Drop for CellChild {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs `folio bench console`.
pub fn run(args: ConsoleBenchArgs) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let workcell = sibling("folio-workcell")?;
    sibling("folio-projector")?;
    let dir = tempfile::tempdir().context("no temporary folder")?;
    let socket = dir.path().join("projector.sock");
    let cell_config = dir.path().join("cell.toml");
    std::fs::write(
        &cell_config,
        format!(
            "[page]\ntemplate = {:?}\nfragments = {}\n\n[robot]\ndashboard_port = 0\nsecondary_port = 0\nrtde_port = 0\ntime_scale = 10.0\n\n[cell]\nlisten = \"127.0.0.1:0\"\n\n[projector]\nsocket = {socket:?}\n",
            args.template, args.pieces
        ),
    )?;
    let mut child = Command::new(workcell)
        .arg("--config")
        .arg(&cell_config)
        .env("RUST_LOG", "error")
        .stdout(Stdio::piped())
        .spawn()
        .context("starting folio-workcell")?;
    let stdout = child.stdout.take().context("folio-workcell's output")?;
    let cell = CellChild(child);
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line)?;
    let ready: serde_json::Value = serde_json::from_str(&line).context("folio-workcell's address line")?;
    let address = |key: &str| -> anyhow::Result<SocketAddr> {
        ready[key]
            .as_str()
            .and_then(|a| a.parse().ok())
            .with_context(|| format!("no {key} address in {line:?}"))
    };
    let cell_port = address("cell")?;
    let dashboard = address("dashboard")?;
    let workspace = dir.path().join("workspace");
    let config = ConsoleConfig {
        camera: CameraConfig::Workcell { address: cell_port },
        robot: RobotConfig {
            host: dashboard.ip(),
            dashboard_port: dashboard.port(),
            secondary_port: address("secondary")?.port(),
            rtde_port: address("rtde")?.port(),
            ..RobotConfig::default()
        },
        projector: ProjectorConfig { socket: Some(socket) },
        session: SessionConfig {
            templates: vec![args.template.clone()],
            mode: SessionMode::Automatic,
            workspace: workspace.clone(),
        },
        ..ConsoleConfig::default()
    };
    let worker = Worker::start(config);
    let mut terminal = Terminal::new(TestBackend::new(args.width, args.height))?;
    let (_no_lines, lines) = mpsc::channel();
    let mut script = Operator::new(cell_port);
    let mut times = Vec::new();
    event_loop(
        &mut terminal,
        &worker,
        &lines,
        Images::halfblocks(),
        &mut OperatorOf(&mut script, &worker),
        &mut |elapsed| times.push(elapsed),
    )
    .map_err(anyhow::Error::msg)?;
    drop(worker);
    drop(cell);
    let mut during: Vec<f64> = times
        .iter()
        .zip(&script.busy_at_key)
        .filter(|(_, busy)| **busy)
        .map(|(t, _)| t.as_secs_f64() * 1e3)
        .collect();
    anyhow::ensure!(!during.is_empty(), "no key was pressed while a job ran");
    during.sort_by(f64::total_cmp);
    let at = |q: f64| during[((during.len() - 1) as f64 * q).round() as usize];
    let store = SessionStore::open(&workspace.join(STORE_FILE))?;
    let session = store.latest_open()?.context("the benchmark's session is gone")?;
    let placed = store.load(session)?.placed().len();
    let report = ConsoleBench {
        keys: during.len(),
        p50_ms: at(0.5),
        p99_ms: at(0.99),
        max_ms: during.last().copied().unwrap_or(0.0),
        jobs: script.done,
        placed,
        terminal: [args.width, args.height],
        seconds: started.elapsed().as_secs_f64(),
    };
    println!("{}", serde_json::to_string(&report)?);
    Ok(ExitCode::SUCCESS)
}

/// The operator's script: the phases, and every key's busy flag.
struct Operator {
    cell: SocketAddr,
    phase: usize,
    phase_since: Instant,
    saw_busy: bool,
    queued: VecDeque<KeyCode>,
    last_key: Instant,
    down: bool,
    busy_at_key: Vec<bool>,
    done: Vec<String>,
}

/// The script's phases: the keys that start each job, and its name.
const PHASES: [(&[char], &str); 3] = [
    (&['c', 'y'], "calibration"),
    (&['d'], "detection"),
    (&['a', 'y'], "automatic placement"),
];

impl Operator {
    fn new(cell: SocketAddr) -> Self {
        Self {
            cell,
            phase: 0,
            phase_since: Instant::now(),
            saw_busy: false,
            queued: VecDeque::new(),
            last_key: Instant::now(),
            down: true,
            busy_at_key: Vec::new(),
            done: Vec::new(),
        }
    }
}

/// The script with the worker it watches.
struct OperatorOf<'a>(&'a mut Operator, &'a Worker);

impl EventSource for OperatorOf<'_> {
    fn next(&mut self, timeout: Duration) -> Result<Option<Event>, String> {
        let Self(op, worker) = self;
        let busy = worker.busy();
        op.saw_busy |= busy;
        let started = op.phase > 0 || op.phase_since.elapsed() > Duration::from_secs(2);
        let ended = op.saw_busy && !busy && op.queued.is_empty();
        if op.phase_since.elapsed() > JOB_LIMIT {
            return Err(format!("the script's phase {} did not end in {JOB_LIMIT:?}", op.phase));
        }
        if ended || (op.phase == 0 && started && !op.saw_busy && op.queued.is_empty() && op.done.is_empty()) {
            if ended {
                if let Some((_, name)) = PHASES.get(op.phase.saturating_sub(1)) {
                    op.done.push((*name).to_string());
                }
            }
            match PHASES.get(op.phase) {
                Some((keys, _)) => {
                    if op.phase == 1 {
                        // The person empties the envelope once the cell is calibrated.
                        RemoteCell::new(op.cell).lay_out().map_err(|e| e.to_string())?;
                    }
                    op.queued.extend(keys.iter().map(|c| KeyCode::Char(*c)));
                    op.phase += 1;
                    op.phase_since = Instant::now();
                    op.saw_busy = false;
                }
                None => op.queued.push_back(KeyCode::Char('q')),
            }
        }
        if let Some(code) = op.queued.pop_front() {
            op.busy_at_key.push(false);
            return Ok(Some(key(code)));
        }
        let wait = KEY_EVERY.saturating_sub(op.last_key.elapsed());
        if wait > timeout {
            std::thread::sleep(timeout);
            return Ok(None);
        }
        std::thread::sleep(wait);
        op.last_key = Instant::now();
        op.down = !op.down;
        op.busy_at_key.push(worker.busy());
        Ok(Some(key(if op.down { KeyCode::Down } else { KeyCode::Up })))
    }
}

fn key(code: KeyCode) -> Event {
    Event::Key(KeyEvent::new(code, KeyModifiers::NONE))
}
