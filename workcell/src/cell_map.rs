//! What the calibration lets the system compute between its frames: camera pixels to table
//! metres (ray ∩ plane, then the table frame), table metres back to camera pixels, and either
//! to projector pixels. Only the calibration file is used, never the world's truth.

use crate::WorkcellError;
use folio_core::CalibrationFile;
use nalgebra::{Point2, Point3};

/// The calibration's maps between camera, table and projector.
pub struct CellMap<'a> {
    file: &'a CalibrationFile,
}

fn lookup(error: impl std::fmt::Display) -> WorkcellError {
    WorkcellError::Invalid(format!("calibration lookup: {error}"))
}

impl<'a> CellMap<'a> {
    /// The maps of `file`, which needs its camera, table (with the frame) and projector parts.
    pub fn new(file: &'a CalibrationFile) -> Result<Self, WorkcellError> {
        let complete = file.camera.is_some()
            && file.projector.is_some()
            && file.table.as_ref().is_some_and(|table| table.cam_t_table.is_some());
        if !complete {
            return Err(WorkcellError::Invalid(
                "the calibration needs its camera, table frame and projector parts".into(),
            ));
        }
        Ok(Self { file })
    }

    /// The table point (table frame, metres) that camera pixel `pixel` sees.
    pub fn table_of_pixel(&self, pixel: Point2<f64>) -> Result<Point2<f64>, WorkcellError> {
        let in_camera = self.file.table_point_in_camera(pixel).map_err(lookup)?;
        let cam_t_table = self.cam_t_table()?;
        let on_table = cam_t_table.inverse().apply(&in_camera);
        Ok(Point2::new(on_table.x, on_table.y))
    }

    /// The camera pixel that sees table point `p` (table frame, metres).
    pub fn pixel_of_table(&self, p: Point2<f64>) -> Result<Point2<f64>, WorkcellError> {
        let in_camera = self.cam_t_table()?.apply(&Point3::new(p.x, p.y, 0.0));
        let camera = self
            .file
            .camera
            .as_ref()
            .map(|c| c.intrinsics)
            .ok_or_else(|| lookup("no camera part"))?;
        camera
            .project(&in_camera.coords)
            .ok_or_else(|| lookup(format!("table point ({:.3}, {:.3}) m is behind the camera", p.x, p.y)))
    }

    /// The projector pixel that lights what camera pixel `pixel` sees.
    pub fn projector_of_pixel(&self, pixel: Point2<f64>) -> Result<[f64; 2], WorkcellError> {
        let p = self.file.projector_pixel(pixel).map_err(lookup)?;
        Ok([p.x, p.y])
    }

    /// The projector pixel that lights table point `p`.
    pub fn projector_of_table(&self, p: Point2<f64>) -> Result<[f64; 2], WorkcellError> {
        self.projector_of_pixel(self.pixel_of_table(p)?)
    }

    fn cam_t_table(&self) -> Result<folio_core::Rigid3, WorkcellError> {
        self.file
            .table
            .as_ref()
            .and_then(|table| table.cam_t_table)
            .ok_or_else(|| lookup("no table frame"))
    }
}
