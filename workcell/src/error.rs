//! The workcell's error: what went wrong, naming the part of the cell.

/// Why the workcell cannot do what was asked.
#[derive(Debug, thiserror::Error)]
pub enum WorkcellError {
    /// An input or setting that cannot work.
    #[error("{0}")]
    Invalid(String),
    /// The simulated robot or a robot client failed.
    #[error("robot: {0}")]
    Robot(String),
    /// A `folio-workcell` process could not be reached or refused a request.
    #[error("{0}")]
    Cell(String),
    /// The headless projector failed.
    #[error("projector: {0}")]
    Projector(String),
    /// A calibration routine failed.
    #[error("calibration: {0}")]
    Calibration(#[from] folio_calib::CalibError),
    /// The page could not be torn.
    #[error("tearing the page: {0}")]
    Page(#[from] crate::page::PageError),
    /// Damage could not be applied.
    #[error("damaging a piece: {0}")]
    Damage(#[from] folio_eval::damage::DamageError),
    /// Segmentation or localisation failed.
    #[error("vision: {0}")]
    Vision(#[from] folio_vision::VisionError),
    /// OpenCV failed.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}
