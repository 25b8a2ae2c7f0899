//! What the console shows of a session, as plain data: the engine builds it after every
//! change, the panes draw it, and the pane tests build it by hand.

use crate::session::store::SessionMode;
use folio_core::placement::PlacementError;

/// A small RGB picture for a pane (a fragment, its target region, the table).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Picture {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Rows of RGB bytes, top first.
    pub rgb: Vec<u8>,
}

/// How far a fragment has come.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FragmentStatus {
    /// Found in the detection area but not located in the template.
    NotLocated,
    /// Located, waiting to be placed.
    Located,
    /// Placed (and not undone).
    Placed,
    /// Its last placement was interrupted: it may still be on the cup.
    Interrupted,
    /// The operator skipped it.
    Skipped,
}

impl FragmentStatus {
    /// The status in a word.
    pub fn word(self) -> &'static str {
        match self {
            Self::NotLocated => "not located",
            Self::Located => "located",
            Self::Placed => "placed",
            Self::Interrupted => "interrupted",
            Self::Skipped => "skipped",
        }
    }
}

/// One fragment as the panes show it.
#[derive(Debug, Clone, PartialEq)]
pub struct FragmentView {
    /// Its index (the number the projector draws).
    pub index: usize,
    /// How far it has come.
    pub status: FragmentStatus,
    /// Its area in the camera frame, pixels.
    pub area_px: u64,
    /// Its pose in the template: rotation, degrees, and scale; `None` until located.
    pub pose: Option<(f64, f64)>,
    /// Its target on the table: centroid in millimetres and turn in degrees.
    pub target: Option<([f64; 2], f64)>,
    /// The pose's verification score, where the method verifies.
    pub verification: Option<f64>,
    /// The method that located it.
    pub method: String,
    /// The camera's measure of its last placement.
    pub error: Option<PlacementError>,
    /// Who placed it, when it is placed.
    pub placed_by: Option<String>,
    /// Why its last placement was interrupted.
    pub note: Option<String>,
    /// Its cut-out.
    pub cutout: Option<Picture>,
    /// The template region it belongs to.
    pub target_region: Option<Picture>,
}

/// The state of a link to a device.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Link {
    /// Not tried yet.
    Unknown,
    /// Connected and answering.
    Up,
    /// Lost or unreachable, and why; the console tries again by itself.
    Down(String),
}

impl Link {
    /// Whether it is up.
    pub fn is_up(&self) -> bool {
        matches!(self, Self::Up)
    }
}

/// The robot pane.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotView {
    /// The controller's address.
    pub address: String,
    /// The link.
    pub link: Link,
    /// What it is doing, in words.
    pub activity: String,
    /// The TCP pose, `[x, y, z, rx, ry, rz]` in metres and radians, when known.
    pub tcp: Option<[f64; 6]>,
    /// Whether the vacuum is on, when known.
    pub air: Option<bool>,
    /// The configured speed and acceleration limits, m/s and m/s².
    pub limits: (f64, f64),
}

/// The projector pane.
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectorView {
    /// The overlay socket.
    pub socket: String,
    /// The link.
    pub link: Link,
    /// What it shows, in words.
    pub scene: String,
}

/// The camera's line.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraView {
    /// The source, in words.
    pub source: String,
    /// The link.
    pub link: Link,
}

/// The calibration pane.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CalibrationView {
    /// Each part (camera, table, projector, robot) and whether it is there.
    pub parts: Vec<(String, bool)>,
    /// How old it is, in words.
    pub age: Option<String>,
    /// Residuals, named, in words.
    pub residuals: Vec<(String, String)>,
    /// Whether the robot may move on it.
    pub valid: bool,
}

/// Everything the panes show.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionView {
    /// The session's number, once one is open.
    pub session: Option<i64>,
    /// Its templates, by name.
    pub templates: Vec<String>,
    /// The one fragments are located in.
    pub active_template: usize,
    /// Who places.
    pub mode: SessionMode,
    /// The fragments of the last detection.
    pub fragments: Vec<FragmentView>,
    /// The last camera frame with the boxes, numbers and targets drawn.
    pub table: Option<Picture>,
    /// The robot.
    pub robot: RobotView,
    /// The projector.
    pub projector: ProjectorView,
    /// The camera.
    pub camera: CameraView,
    /// The calibration.
    pub calibration: CalibrationView,
}

impl SessionView {
    /// Fragments placed, located (placed or not) and detected.
    pub fn counts(&self) -> (usize, usize, usize) {
        let placed = self
            .fragments
            .iter()
            .filter(|f| f.status == FragmentStatus::Placed)
            .count();
        let located = self.fragments.iter().filter(|f| f.pose.is_some()).count();
        (placed, located, self.fragments.len())
    }
}
