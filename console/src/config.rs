//! The console's configuration: `~/.config/folio/config.toml`, then a session's own file,
//! each over the defaults. Every key is optional. Within `[robot]`, `[projector]` and
//! `[session]` a later file overrides key by key; a later `[camera]` replaces the earlier one
//! whole, since it may name another kind of source. Each file is checked on its own first, so
//! that an unknown key or a value out of range is reported with the file it is in.

use crate::session::store::SessionMode;
use folio_robot::motion::limits::MotionLimits;
use folio_robot::sim::SimConfig;
use folio_vision::frame_source::{
    FrameSource, GenicamCamera, ImageFolder, StillImage, Video, VideoInput, DEFAULT_FRAME_TIMEOUT,
};
use folio_workcell::calibrate::CellDesign;
use folio_workcell::cell_protocol::DEFAULT_CELL_PORT;
use folio_workcell::remote_cell::RemoteCell;
use serde::Deserialize;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The user's configuration file, under the user's configuration folder.
pub fn user_config_path() -> Option<PathBuf> {
    dirs::config_dir().map(|dir| dir.join("folio").join("config.toml"))
}

/// Everything the console is configured with.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ConsoleConfig {
    /// Where frames come from.
    pub camera: CameraConfig,
    /// The robot's address and motion limits.
    pub robot: RobotConfig,
    /// The projector's overlay socket.
    pub projector: ProjectorConfig,
    /// The session's templates, mode and store.
    pub session: SessionConfig,
    /// The cell's design, for a cell that does not serve its own.
    pub cell: CellDesignConfig,
}

/// `[cell]`: where a real cell's design is kept. A virtual cell serves its own (`DESIGN` on
/// its cell port), which a file named here overrides.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct CellDesignConfig {
    /// A JSON file of `folio_workcell::calibrate::CellDesign`: the mat's and the target's
    /// boards, the projector's frame, the target's mount, the base's place, the areas, the
    /// page's size and the paper's thickness.
    pub design: Option<PathBuf>,
}

impl CellDesignConfig {
    /// The design in the file named, if one is; the error names the file and the problem.
    pub fn load(&self) -> Result<Option<CellDesign>, String> {
        let Some(path) = &self.design else {
            return Ok(None);
        };
        let text = read_limited(path)?.ok_or_else(|| format!("cell.design: {}: no such file", path.display()))?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| format!("cell.design: {}: not a cell design: {e}", path.display()))
    }
}

/// The longest configuration file read, bytes: a file longer than this is not one.
pub const MAX_CONFIG_BYTES: usize = 1 << 20;

/// `[camera]`: one kind of source, named by `source`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "source", rename_all = "kebab-case", deny_unknown_fields)]
pub enum CameraConfig {
    /// The virtual workcell's camera (`folio-workcell`'s cell port).
    Workcell {
        /// The cell port.
        #[serde(default = "default_cell_address")]
        address: SocketAddr,
    },
    /// A GigE Vision or USB3 Vision camera through aravis.
    Genicam {
        /// The camera's id (as `arv-camera-test-0.8` lists it) or IP address.
        id: String,
        /// Exposure to set, microseconds; the camera's own when absent.
        exposure_us: Option<f64>,
        /// Gain to set, dB; the camera's own when absent.
        gain_db: Option<f64>,
        /// Seconds without a complete frame before the camera counts as lost.
        #[serde(default = "default_frame_timeout_s")]
        frame_timeout_s: f64,
    },
    /// A USB camera through V4L2 (`/dev/video<device>`).
    V4l2 {
        /// The device number.
        device: i32,
    },
    /// A video file.
    Video {
        /// The file.
        path: PathBuf,
    },
    /// A folder of recorded frames, played in name order.
    Folder {
        /// The folder.
        path: PathBuf,
    },
    /// One image, read afresh at every grab.
    Image {
        /// The file.
        path: PathBuf,
    },
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self::Workcell {
            address: default_cell_address(),
        }
    }
}

fn default_cell_address() -> SocketAddr {
    SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), DEFAULT_CELL_PORT)
}

fn default_frame_timeout_s() -> f64 {
    DEFAULT_FRAME_TIMEOUT.as_secs_f64()
}

impl CameraConfig {
    /// What is out of range, naming the key.
    fn check(&self) -> Result<(), String> {
        match self {
            Self::Genicam {
                id,
                exposure_us,
                gain_db,
                frame_timeout_s,
            } => {
                if id.trim().is_empty() {
                    return Err("camera.id must name a camera".into());
                }
                if exposure_us.is_some_and(|e| !(e.is_finite() && e > 0.0)) {
                    return Err("camera.exposure_us must be above 0".into());
                }
                if gain_db.is_some_and(|g| !g.is_finite()) {
                    return Err("camera.gain_db must be a finite number".into());
                }
                if !(frame_timeout_s.is_finite() && (0.1..=60.0).contains(frame_timeout_s)) {
                    return Err(format!(
                        "camera.frame_timeout_s must be 0.1 to 60, not {frame_timeout_s}"
                    ));
                }
                Ok(())
            }
            Self::V4l2 { device } if *device < 0 => Err(format!("camera.device must be 0 or more, not {device}")),
            _ => Ok(()),
        }
    }

    /// Opens the source; an error names it.
    pub fn open(&self) -> Result<Box<dyn FrameSource + Send>, folio_vision::VisionError> {
        Ok(match self {
            Self::Workcell { address } => Box::new(RemoteCell::new(*address)),
            Self::Genicam {
                id,
                exposure_us,
                gain_db,
                frame_timeout_s,
            } => {
                let mut camera = GenicamCamera::open(id)?;
                if let Some(exposure) = exposure_us {
                    camera.set_exposure_us(*exposure)?;
                }
                if let Some(gain) = gain_db {
                    camera.set_gain_db(*gain)?;
                }
                camera.set_frame_timeout(Duration::from_secs_f64(*frame_timeout_s));
                Box::new(camera)
            }
            Self::V4l2 { device } => Box::new(Video::open(VideoInput::Device(*device))?),
            Self::Video { path } => Box::new(Video::open(VideoInput::File(path.clone()))?),
            Self::Folder { path } => Box::new(ImageFolder::open(path)?),
            Self::Image { path } => Box::new(StillImage::new(path)),
        })
    }
}

/// `[robot]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// The controller's address.
    pub host: IpAddr,
    /// Dashboard server port.
    pub dashboard_port: u16,
    /// Secondary interface port.
    pub secondary_port: u16,
    /// RTDE port.
    pub rtde_port: u16,
    /// The highest tool speed, m/s, above 0 and at most the planner's own limit.
    pub max_speed_m_s: f64,
    /// The highest tool acceleration, m/s², above 0 and at most the planner's own limit.
    pub max_acceleration_m_s2: f64,
}

impl Default for RobotConfig {
    /// UR's ports on loopback (the simulated UR3's), the planner's limits.
    fn default() -> Self {
        let sim = SimConfig::default();
        let limits = MotionLimits::default();
        Self {
            host: sim.host,
            dashboard_port: sim.dashboard_port,
            secondary_port: sim.secondary_port,
            rtde_port: sim.rtde_port,
            max_speed_m_s: limits.max_speed,
            max_acceleration_m_s2: limits.max_acceleration,
        }
    }
}

impl RobotConfig {
    fn check(&self) -> Result<(), String> {
        for (key, port) in [
            ("dashboard_port", self.dashboard_port),
            ("secondary_port", self.secondary_port),
            ("rtde_port", self.rtde_port),
        ] {
            if port == 0 {
                return Err(format!("robot.{key} must be a port, 1 to 65535"));
            }
        }
        let limits = MotionLimits::default();
        for (key, value, most) in [
            ("max_speed_m_s", self.max_speed_m_s, limits.max_speed),
            (
                "max_acceleration_m_s2",
                self.max_acceleration_m_s2,
                limits.max_acceleration,
            ),
        ] {
            if !(value.is_finite() && value > 0.0 && value <= most) {
                return Err(format!("robot.{key} must be above 0 and at most {most}, not {value}"));
            }
        }
        Ok(())
    }

    /// The planner's limits with this configuration's speed and acceleration.
    pub fn motion_limits(&self) -> MotionLimits {
        MotionLimits {
            max_speed: self.max_speed_m_s,
            max_acceleration: self.max_acceleration_m_s2,
            ..MotionLimits::default()
        }
    }
}

/// `[projector]`: the same table as `folio-workcell`'s, so that both find one socket.
pub use folio_workcell::cell_config::ProjectorConfig;

/// `[session]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SessionConfig {
    /// The reference pages the fragments are located in.
    pub templates: Vec<PathBuf>,
    /// `manual` or `automatic`.
    pub mode: SessionMode,
    /// The folder holding the session store (`folio.db`).
    pub workspace: PathBuf,
}

impl Default for SessionConfig {
    fn default() -> Self {
        Self {
            templates: vec![PathBuf::from("data/references/handwritten/letter-1882.jpg")],
            mode: SessionMode::Manual,
            workspace: PathBuf::from("folio-workspace"),
        }
    }
}

impl SessionConfig {
    fn check(&self) -> Result<(), String> {
        if self.templates.is_empty() {
            return Err("session.templates must name at least one template".into());
        }
        Ok(())
    }
}

impl ConsoleConfig {
    /// What is out of range, naming the key.
    pub fn check(&self) -> Result<(), String> {
        self.camera.check()?;
        self.robot.check()?;
        self.cell.load()?;
        self.session.check()
    }

    /// The defaults overlaid by each of `files` in turn (missing ones skipped); each file is
    /// read and checked on its own first, and an error names it.
    pub fn load_layered(files: &[PathBuf]) -> Result<Self, String> {
        let mut merged = toml::Table::new();
        for path in files {
            let Some(table) = read_checked(path)? else {
                continue;
            };
            for (key, value) in table {
                match (merged.get_mut(&key), value) {
                    (Some(toml::Value::Table(earlier)), toml::Value::Table(later)) if key != "camera" => {
                        earlier.extend(later);
                    }
                    (_, value) => {
                        merged.insert(key, value);
                    }
                }
            }
        }
        let config: Self = merged
            .try_into()
            .map_err(|e| format!("the configuration of {}: {}", describe(files), one_line(&e)))?;
        config
            .check()
            .map_err(|e| format!("the configuration of {}: {e}", describe(files)))?;
        Ok(config)
    }
}

/// A file's table, checked alone; `None` when the file does not exist.
/// A file's text, at most [`MAX_CONFIG_BYTES`]; `None` when it does not exist.
fn read_limited(path: &Path) -> Result<Option<String>, String> {
    let file = match std::fs::File::open(path) {
        Ok(file) => file,
        Err(error) if error.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(error) => return Err(format!("{}: cannot read it: {error}", path.display())),
    };
    let mut text = String::new();
    let limit = u64::try_from(MAX_CONFIG_BYTES).unwrap_or(u64::MAX);
    std::io::Read::read_to_string(&mut std::io::Read::take(file, limit + 1), &mut text)
        .map_err(|e| format!("{}: cannot read it: {e}", path.display()))?;
    if text.len() > MAX_CONFIG_BYTES {
        return Err(format!(
            "{}: a configuration is at most {MAX_CONFIG_BYTES} bytes; this one is longer",
            path.display()
        ));
    }
    Ok(Some(text))
}

fn read_checked(path: &Path) -> Result<Option<toml::Table>, String> {
    let Some(text) = read_limited(path)? else {
        return Ok(None);
    };
    let table: toml::Table = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let alone: ConsoleConfig = table
        .clone()
        .try_into()
        .map_err(|e| format!("{}: {}", path.display(), one_line(&e)))?;
    alone.check().map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(Some(table))
}

/// A deserialisation error on one line ("unknown field `x` ... in `robot`").
fn one_line(error: &toml::de::Error) -> String {
    error.to_string().split_whitespace().collect::<Vec<_>>().join(" ")
}

fn describe(files: &[PathBuf]) -> String {
    files
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(" and ")
}
