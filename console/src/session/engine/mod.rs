//! The session's state machine: what each operator command does to the cell and the store.
//! It owns the connections (camera, projector, robot, and the cell port of a virtual cell),
//! the calibration and the located fragments, and commits every change to the store before
//! the view that shows it is built. The console's worker thread runs it; nothing here draws.
//!
//! A placement is begun in the store before the robot moves and finished only when the
//! pick and place ended by itself; a stop, a lost connection or any error interrupts it, so
//! a stopped placement is never taken for a finished one.
//!
//! Here: the commands, the devices, calibration, detection and guidance; `placing` holds the
//! placements and their measure, `view_of` the view built for the panes.

mod placing;
mod view_of;

use crate::config::{CameraConfig, ConsoleConfig};
use crate::session::store::{DecisionKind, SessionId, SessionMode, SessionState, SessionStore, StoredPose};
use crate::session::view::Link;
use folio_core::job::{CancelToken, Progress};
use folio_core::overlay::{Message, Reply, Scene};
use folio_core::overlay_client::OverlayClient;
use folio_core::CalibrationFile;
use folio_eval::bench::{run_bench, BenchConfig};
use folio_eval::damage::{DamageFamily, DamageLevel};
use folio_eval::documents::discover_documents;
use folio_eval::experiment::Experiment;
use folio_eval::tear::TearParams;
use folio_robot::motion::arm::{CellAddresses, Sample, StopHandle};
use folio_vision::cache::FeatureCache;
use folio_vision::frame_source::FrameSource;
use folio_workcell::calibrate::{calibrate, next_frame, CellDesign};
use folio_workcell::pipeline::{Located, Pipeline};
use folio_workcell::remote_cell::RemoteCell;
use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;
use std::collections::BTreeMap;
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

/// The store's file in the workspace.
pub const STORE_FILE: &str = "folio.db";

/// The calibration's file in the workspace.
pub const CALIBRATION_FILE: &str = "calibration.json";

/// The bundled reference documents the console's short bench runs on.
const BENCH_REFERENCES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/references");

/// How long connecting to the robot may take; the worker tries again while idle.
const ROBOT_CONNECT_TIMEOUT: Duration = Duration::from_secs(3);

/// The largest side of the cut-out and target pictures sent to the panes, pixels.
const PREVIEW_PX: i32 = 96;

/// What the operator asks of the session.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Calibrate the cell: intrinsics, table, projector, hand-eye.
    Calibrate,
    /// Take a frame, find the fragments in the detection area and locate them.
    Detect,
    /// Project the guidance of a fragment: its target outline and orientation.
    Guide(usize),
    /// Have the robot place a fragment (or go on with its interrupted placement).
    RobotPlace(usize),
    /// The operator placed a fragment by hand; measure it.
    HandPlaced(usize),
    /// Take back a fragment's placement.
    Undo(usize),
    /// Leave a fragment out.
    Skip(usize),
    /// Change who places.
    SetMode(SessionMode),
    /// Place every located fragment in turn by robot; stop at the first failure.
    PlaceAll,
    /// Locate in the next template of the session.
    NextTemplate,
    /// Write the session's export.
    Export,
    /// Finish the session and start a new one.
    NewSession,
    /// Try the devices that are down again.
    Reconnect,
    /// A short locate benchmark: the first bundled document, every damage level, rotations.
    Bench,
}

impl Command {
    /// The job's name, as the panes show it.
    pub fn job(&self) -> String {
        match self {
            Self::Calibrate => "calibration".into(),
            Self::Detect => "detection".into(),
            Self::Guide(k) => format!("guidance of fragment {k}"),
            Self::RobotPlace(k) => format!("robot placing fragment {k}"),
            Self::HandPlaced(k) => format!("checking fragment {k}"),
            Self::Undo(k) => format!("undoing fragment {k}"),
            Self::Skip(k) => format!("skipping fragment {k}"),
            Self::SetMode(mode) => format!("mode {}", mode_word(*mode)),
            Self::PlaceAll => "automatic placement".into(),
            Self::NextTemplate => "next template".into(),
            Self::Export => "export".into(),
            Self::NewSession => "new session".into(),
            Self::Reconnect => "reconnecting".into(),
            Self::Bench => "bench".into(),
        }
    }
}

fn mode_word(mode: SessionMode) -> &'static str {
    match mode {
        SessionMode::Manual => "manual",
        SessionMode::Automatic => "automatic",
    }
}

/// Where the stop key finds the robot: the stop handle of the connection in use, shared
/// with the UI thread.
pub type StopSlot = Arc<Mutex<Option<StopHandle>>>;

/// A failed command, in words for the log.
pub type Failure = String;

/// The session with its cell.
pub struct Engine {
    config: ConsoleConfig,
    workspace: PathBuf,
    store: SessionStore,
    session: SessionId,
    camera: Box<dyn FrameSource + Send>,
    camera_link: Link,
    /// The virtual cell's port, when the camera is a `folio-workcell`'s: its design and the
    /// person who mounts the target during calibration.
    cell: Option<RemoteCell>,
    overlay: Option<OverlayClient>,
    projector_link: Link,
    scene: String,
    /// The robot's last RTDE sample, from the last connection.
    last_sample: Option<Sample>,
    robot_link: Link,
    robot_activity: String,
    stop: StopSlot,
    design: Option<CellDesign>,
    calibration: Option<CalibrationFile>,
    calibrated_at: Option<SystemTime>,
    pipeline: Option<Pipeline>,
    located: BTreeMap<usize, Located>,
    /// The fragment whose guidance is shown, and the frame taken before it was placed.
    guided: Option<(usize, Mat)>,
    last_frame: Option<Mat>,
}

impl Engine {
    /// Opens the workspace's store and resumes its open session (or starts one), loads the
    /// calibration kept there, and opens the camera; devices that are down are reported in
    /// the view and tried again later. Returns the placements the resume found interrupted.
    pub fn open(config: ConsoleConfig, stop: StopSlot) -> Result<(Self, Vec<String>), Failure> {
        let workspace = config.session.workspace.clone();
        std::fs::create_dir_all(&workspace)
            .map_err(|e| format!("{}: cannot create the workspace: {e}", workspace.display()))?;
        let mut store = SessionStore::open(&workspace.join(STORE_FILE)).map_err(|e| e.to_string())?;
        let calibration_path = workspace.join(CALIBRATION_FILE);
        let calibration = if calibration_path.exists() {
            Some(CalibrationFile::load(&calibration_path).map_err(|e| e.to_string())?)
        } else {
            None
        };
        let calibrated_at = std::fs::metadata(&calibration_path).and_then(|m| m.modified()).ok();
        let templates: Vec<String> = config
            .session
            .templates
            .iter()
            .map(|p| p.display().to_string())
            .collect();
        let (session, reported) = match store.latest_open().map_err(|e| e.to_string())? {
            Some(session) => {
                let (_, interrupted) = store.resume(session).map_err(|e| e.to_string())?;
                let reported = interrupted
                    .iter()
                    .map(|p| {
                        format!(
                            "fragment {}'s placement was interrupted ({}): it may still be on the cup, or lie where the robot left it",
                            p.record.fragment,
                            p.note.as_deref().unwrap_or("no reason kept")
                        )
                    })
                    .collect();
                (session, reported)
            }
            None => (
                store
                    .create_session(&templates, config.session.mode, calibration.as_ref())
                    .map_err(|e| e.to_string())?,
                Vec::new(),
            ),
        };
        let (camera, camera_link) = match config.camera.open() {
            Ok(camera) => (camera, Link::Up),
            Err(error) => (
                Box::new(Unavailable(error.to_string())) as Box<dyn FrameSource + Send>,
                Link::Down(error.to_string()),
            ),
        };
        let cell = match config.camera {
            CameraConfig::Workcell { address } => Some(RemoteCell::new(address)),
            _ => None,
        };
        let mut engine = Self {
            config,
            workspace,
            store,
            session,
            camera,
            camera_link,
            cell,
            overlay: None,
            projector_link: Link::Unknown,
            scene: "nothing".into(),
            last_sample: None,
            robot_link: Link::Unknown,
            robot_activity: "idle".into(),
            stop,
            design: None,
            calibration,
            calibrated_at,
            pipeline: None,
            located: BTreeMap::new(),
            guided: None,
            last_frame: None,
        };
        engine.restore_located()?;
        Ok((engine, reported))
    }

    /// The session's number.
    pub fn session(&self) -> SessionId {
        self.session
    }

    /// Tries again the projector and the robot if they are down; returns what changed, for
    /// the log.
    pub fn reconnect(&mut self) -> Vec<String> {
        let mut said = Vec::new();
        if self.overlay.is_none() {
            let socket = self.config.projector.socket_path();
            match OverlayClient::connect(&socket, "folio console") {
                Ok(client) => {
                    self.overlay = Some(client);
                    if self.projector_link != Link::Unknown {
                        said.push(format!("projector at {} connected again", socket.display()));
                    }
                    self.projector_link = Link::Up;
                }
                Err(error) => self.projector_link = Link::Down(error.to_string()),
            }
        }
        let was = self.robot_link.clone();
        if was.is_up() {
            // A robot that is up is only knocked at, to find out that it went away.
            let dashboard = self.robot_addresses().dashboard;
            if let Err(error) = TcpStream::connect_timeout(&dashboard, ROBOT_CONNECT_TIMEOUT) {
                self.robot_link = Link::Down(error.to_string());
                said.push(format!("the robot at {dashboard} is lost: {error}"));
            }
            return said;
        }
        if let Ok(cell) = self.connect_robot() {
            self.last_sample = cell.last_sample();
            if matches!(was, Link::Down(_)) {
                said.push(format!("robot at {} connected again", self.config.robot.host));
            }
        }
        said
    }

    /// Runs one command; its outcome in words for the log.
    pub fn run(&mut self, command: &Command, progress: &Progress, cancel: &CancelToken) -> Result<String, Failure> {
        match command {
            Command::Calibrate => self.calibrate(progress, cancel),
            Command::Detect => self.detect(progress, cancel),
            Command::Guide(k) => self.guide(*k),
            Command::RobotPlace(k) => self.robot_place(*k, progress, cancel),
            Command::HandPlaced(k) => self.hand_placed(*k),
            Command::Undo(k) => self.undo(*k),
            Command::Skip(k) => {
                self.store
                    .record_decision(self.session, Some(*k), DecisionKind::Skip, "skipped by the operator")
                    .map_err(|e| e.to_string())?;
                Ok(format!("fragment {k} skipped"))
            }
            Command::SetMode(mode) => {
                self.store.set_mode(self.session, *mode).map_err(|e| e.to_string())?;
                Ok(format!("mode is now {}", mode_word(*mode)))
            }
            Command::PlaceAll => self.place_all(progress, cancel),
            Command::NextTemplate => self.next_template(),
            Command::Export => self.export(),
            Command::NewSession => self.new_session(),
            Command::Bench => self.bench(progress, cancel),
            Command::Reconnect => {
                let said = self.reconnect();
                Ok(if said.is_empty() {
                    "no device came back".into()
                } else {
                    said.join("; ")
                })
            }
        }
    }

    fn robot_addresses(&self) -> CellAddresses {
        let robot = &self.config.robot;
        CellAddresses {
            dashboard: SocketAddr::new(robot.host, robot.dashboard_port),
            secondary: SocketAddr::new(robot.host, robot.secondary_port),
            rtde: SocketAddr::new(robot.host, robot.rtde_port),
        }
    }

    fn state(&self) -> Result<SessionState, Failure> {
        self.store.load(self.session).map_err(|e| e.to_string())
    }

    /// The session's active template in `state`: its position and its file.
    fn active_template(&self, state: &SessionState) -> Result<(usize, PathBuf), Failure> {
        let templates = &self.config.session.templates;
        let names = &state.summary.templates;
        let active = state
            .decisions
            .iter()
            .rfind(|d| d.kind == DecisionKind::Mode && d.detail.starts_with("template "))
            .and_then(|d| names.iter().position(|n| d.detail == format!("template {n}")))
            .unwrap_or(0);
        let path = names
            .get(active)
            .map(PathBuf::from)
            .or_else(|| templates.first().cloned())
            .ok_or("the session has no template (session.templates in the configuration)")?;
        Ok((active, path))
    }

    /// A camera frame; a camera that fails is reported down and opened again next time.
    fn grab(&mut self) -> Result<Mat, Failure> {
        match next_frame(self.camera.as_mut()) {
            Ok(frame) => {
                if matches!(self.camera_link, Link::Down(_)) {
                    tracing::info!("the camera ({}) sends again", self.camera.describe());
                }
                self.camera_link = Link::Up;
                self.last_frame = Some(frame.clone());
                Ok(frame)
            }
            Err(error) => {
                let said = format!("the camera ({}): {error}", self.camera.describe());
                self.camera_link = Link::Down(said.clone());
                if let Ok(camera) = self.config.camera.open() {
                    self.camera = camera;
                }
                Err(said)
            }
        }
    }

    fn show(&mut self, scene: Scene, what: &str) -> Result<(), Failure> {
        if self.overlay.is_none() {
            self.reconnect();
        }
        let overlay = self.overlay.as_mut().ok_or_else(|| {
            format!(
                "the projector is not connected ({})",
                self.config.projector.socket_path().display()
            )
        })?;
        match overlay.send(&Message::Scene(scene)) {
            Ok(Reply::Ok) => {
                self.scene = what.to_owned();
                Ok(())
            }
            Ok(other) => Err(format!("the projector answered {other:?}")),
            Err(error) => {
                self.overlay = None;
                self.projector_link = Link::Down(error.to_string());
                Err(format!("the projector: {error}"))
            }
        }
    }

    fn design(&mut self) -> Result<CellDesign, Failure> {
        if let Some(design) = &self.design {
            return Ok(design.clone());
        }
        let design = match (self.config.cell.load()?, self.cell.as_mut()) {
            (Some(design), _) => design,
            (None, Some(cell)) => cell.design().map_err(|e| e.to_string())?,
            (None, None) => {
                return Err(
                    "no cell design: name the cell's design file in cell.design (docs/operator-guide.md)".into(),
                )
            }
        };
        self.design = Some(design.clone());
        Ok(design)
    }

    fn calibrate(&mut self, progress: &Progress, cancel: &CancelToken) -> Result<String, Failure> {
        let design = self.design()?;
        if self.overlay.is_none() {
            self.reconnect();
        }
        // Calibration drives the arm through its own connection; the stop key reaches it
        // through the dashboard, with the handle of a connection made for it.
        drop(self.connect_robot()?);
        let addresses = self.robot_addresses();
        let overlay = self.overlay.as_mut().ok_or("the projector is not connected")?;
        let person = self
            .cell
            .as_mut()
            .ok_or("calibration needs the cell's person (the virtual workcell's cell port)")?;
        self.robot_activity = "calibrating".into();
        let done = calibrate(
            &design,
            addresses,
            person,
            self.camera.as_mut(),
            overlay,
            progress,
            cancel,
        );
        self.robot_activity = "idle".into();
        let done = done.map_err(|e| e.to_string())?;
        let path = self.workspace.join(CALIBRATION_FILE);
        done.file.save(&path).map_err(|e| e.to_string())?;
        self.store
            .set_calibration(self.session, &done.file)
            .map_err(|e| e.to_string())?;
        let rms = done.file.camera.as_ref().map_or(f64::NAN, |c| c.rms_px);
        self.calibration = Some(done.file);
        self.calibrated_at = Some(SystemTime::now());
        self.pipeline = None;
        self.reconnect();
        Ok(format!(
            "calibrated from {} views (RMS {rms:.3} px), kept in {}",
            done.views_used,
            path.display()
        ))
    }

    /// The pipeline of the active template on the calibration, built once per change.
    fn pipeline(&mut self, frame_size: [i32; 2]) -> Result<&Pipeline, Failure> {
        self.ensure_pipeline(frame_size)?;
        self.pipeline.as_ref().ok_or_else(|| "no pipeline".to_string())
    }

    fn ensure_pipeline(&mut self, frame_size: [i32; 2]) -> Result<(), Failure> {
        if self.pipeline.is_none() {
            let file = self
                .calibration
                .clone()
                .ok_or("the cell is not calibrated: press c to calibrate")?;
            let site = self.design()?.site;
            let (_, path) = self.active_template(&self.state()?)?;
            let reference = folio_vision::images::read_bgr(&path).map_err(|e| e.to_string())?;
            let name = path.display().to_string();
            let pipeline = Pipeline::new(file, site, &reference, &name, folio_vision::DEFAULT_METHOD, frame_size)
                .map_err(|e| e.to_string())?;
            self.pipeline = Some(pipeline);
        }
        Ok(())
    }

    fn detect(&mut self, progress: &Progress, cancel: &CancelToken) -> Result<String, Failure> {
        self.show(Scene::default(), "nothing")?;
        let frame = self.grab()?;
        let state = self.state()?;
        let (active, _) = self.active_template(&state)?;
        let first_index = state.fragments.iter().map(|f| f.index).max().unwrap_or(0);
        let pipeline = self.pipeline([frame.cols(), frame.rows()])?;
        progress.say("segmenting the detection area");
        let mut fragments = pipeline.detect(&frame, 1).map_err(|e| e.to_string())?;
        for fragment in &mut fragments {
            fragment.record.index += first_index;
        }
        let located = pipeline
            .locate(&frame, &fragments, progress, cancel)
            .map_err(|e| e.to_string())?;
        let template_name = state.summary.templates.get(active).cloned().unwrap_or_default();
        let records: Vec<_> = fragments.iter().map(|f| f.record.clone()).collect();
        self.store
            .set_fragments(self.session, &records)
            .map_err(|e| e.to_string())?;
        for fragment in &fragments {
            let cutout = fragment.cutout(&frame).map_err(|e| e.to_string())?;
            let png = png_bytes(&cutout)?;
            self.store
                .set_cutout(self.session, fragment.record.index, &png)
                .map_err(|e| e.to_string())?;
        }
        self.located
            .retain(|k, _| state.fragments.iter().any(|f| f.index == *k));
        for found in located {
            let pose = StoredPose {
                template: template_name.clone(),
                template_t_frame: found.template_t_frame,
                score: found.verification.unwrap_or(0.0),
                method: folio_vision::DEFAULT_METHOD.into(),
            };
            self.store
                .set_pose(self.session, found.record.index, &pose)
                .map_err(|e| e.to_string())?;
            self.located.insert(found.record.index, found);
        }
        let new = self.located.keys().filter(|k| **k > first_index).count();
        Ok(format!("{} fragments found, {new} located", fragments.len()))
    }

    fn located(&self, k: usize) -> Result<&Located, Failure> {
        self.located
            .get(&k)
            .ok_or_else(|| format!("fragment {k} is not located"))
    }

    fn guide(&mut self, k: usize) -> Result<String, Failure> {
        let frame = self.grab()?;
        let state = self.state()?;
        let placed = state.placed();
        self.ensure_pipeline([frame.cols(), frame.rows()])?;
        let pipeline = self.pipeline.as_ref().ok_or("no pipeline")?;
        let selected = self
            .located
            .get(&k)
            .ok_or_else(|| format!("fragment {k} is not located"))?;
        let others = self
            .located
            .values()
            .filter(|l| l.record.index != k && !placed.contains(&l.record.index))
            .map(|l| &l.record)
            .collect();
        let scene = pipeline.guidance(selected, others).map_err(|e| e.to_string())?;
        let shown = pipeline
            .hand_move(&selected.record, &selected.template_t_frame)
            .map_err(|e| e.to_string())?;
        self.show(scene, &format!("the target of fragment {k}"))?;
        self.guided = Some((k, frame));
        Ok(format!(
            "fragment {k} lies at ({:.1}, {:.1}) mm; its target is ({:.1}, {:.1}) mm, turned {:.1} deg",
            shown.from_m[0] * 1e3,
            shown.from_m[1] * 1e3,
            shown.to_m[0] * 1e3,
            shown.to_m[1] * 1e3,
            shown.turn_rad.to_degrees()
        ))
    }

    fn next_template(&mut self) -> Result<String, Failure> {
        let state = self.state()?;
        let names = &state.summary.templates;
        if names.len() < 2 {
            return Err("the session has one template".into());
        }
        let (active, _) = self.active_template(&state)?;
        let next = names
            .get((active + 1) % names.len())
            .cloned()
            .ok_or("no next template")?;
        self.store
            .record_decision(self.session, None, DecisionKind::Mode, &format!("template {next}"))
            .map_err(|e| e.to_string())?;
        self.pipeline = None;
        self.located.clear();
        Ok(format!("fragments are now located in {next}; detect again"))
    }

    fn export(&mut self) -> Result<String, Failure> {
        let dir = self.workspace.join(format!("export-session-{}", self.session));
        // The poses are in the pixels of the template as the pipeline scales it.
        if self.pipeline.is_none() && self.calibration.is_some() {
            let frame = match self.last_frame.clone() {
                Some(frame) => frame,
                None => self.grab()?,
            };
            self.ensure_pipeline([frame.cols(), frame.rows()])?;
        }
        let template = self.pipeline.as_ref().map(|p| p.template_image().clone());
        let written = self
            .store
            .export(self.session, &dir, template.as_ref())
            .map_err(|e| e.to_string())?;
        Ok(format!("exported {} files to {}", written.len(), dir.display()))
    }

    fn bench(&mut self, progress: &Progress, cancel: &CancelToken) -> Result<String, Failure> {
        let references = PathBuf::from(BENCH_REFERENCES);
        let documents = discover_documents(&references).map_err(|e| e.to_string())?;
        let config = BenchConfig {
            documents: documents.into_iter().take(1).collect(),
            methods: vec![folio_vision::DEFAULT_METHOD.into()],
            family: DamageFamily::Classic,
            levels: DamageLevel::all().to_vec(),
            experiments: vec![Experiment::Rotation],
            fragments_per_document: 1,
            seed: 2026,
            template_px: 1600,
            tear: TearParams::default(),
        };
        let run =
            run_bench(&config, &FeatureCache::in_user_cache_dir(), progress, cancel).map_err(|e| e.to_string())?;
        let dir = self.workspace.join("bench-report");
        let summary = run.write_report(&config, &dir).map_err(|e| e.to_string())?;
        let rate = summary
            .best_overall_percent
            .iter()
            .map(|(experiment, percent)| format!("{experiment} {percent:.1} % failed"))
            .collect::<Vec<_>>()
            .join(", ");
        Ok(format!(
            "{} trials, {rate}; report in {}",
            run.trials.len(),
            dir.display()
        ))
    }

    fn new_session(&mut self) -> Result<String, Failure> {
        self.store.finish_session(self.session).map_err(|e| e.to_string())?;
        let templates: Vec<String> = self
            .config
            .session
            .templates
            .iter()
            .map(|p| p.display().to_string())
            .collect();
        self.session = self
            .store
            .create_session(&templates, self.config.session.mode, self.calibration.as_ref())
            .map_err(|e| e.to_string())?;
        self.located.clear();
        self.guided = None;
        Ok(format!("session {} started", self.session))
    }

    /// The located fragments of a resumed session, from the store's poses and cut-outs.
    fn restore_located(&mut self) -> Result<(), Failure> {
        let state = self.state()?;
        for record in &state.fragments {
            let Some(pose) = state.poses.get(&record.index) else {
                continue;
            };
            let cutout = self
                .store
                .cutout(self.session, record.index)
                .map_err(|e| e.to_string())?
                .unwrap_or_default();
            self.located.insert(
                record.index,
                Located {
                    record: record.clone(),
                    cutout,
                    template_t_frame: pose.template_t_frame,
                    verification: Some(pose.score),
                },
            );
        }
        Ok(())
    }
}

/// A picture as PNG bytes.
fn png_bytes(image: &Mat) -> Result<Vec<u8>, Failure> {
    let mut bytes = Vector::<u8>::new();
    if imgcodecs::imencode(".png", image, &mut bytes, &Vector::new()).map_err(|e| e.to_string())? {
        Ok(bytes.to_vec())
    } else {
        Err("a cut-out could not be encoded".into())
    }
}

/// A camera that could not be opened: every frame is the error it gave.
struct Unavailable(String);

impl FrameSource for Unavailable {
    fn describe(&self) -> String {
        "no camera".into()
    }

    fn grab(&mut self) -> Result<Option<Mat>, folio_vision::VisionError> {
        Err(folio_vision::VisionError::FrameSource {
            source_name: "the configured camera".into(),
            problem: self.0.clone(),
        })
    }
}
