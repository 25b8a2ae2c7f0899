//! The ChArUco calibration board: its config file, the OpenCV board built from it, a printable
//! image of it, and the 3D positions of its chessboard corners.
//!
//! The board frame is OpenCV's (4.6 layout): origin at the outer top-left corner of the
//! top-left square (which is black), x along the rows of squares, y down the columns, z into
//! the board, in metres. Chessboard inner corner `id` sits at
//! `((id % (squares_x - 1) + 1) · square, (id / (squares_x - 1) + 1) · square, 0)`.

use crate::error::{CalibError, Result};
use nalgebra::{Matrix3, Point3};
use opencv::aruco::{self, CharucoBoard, Dictionary};
use opencv::core::{self, Mat, Ptr, Size};
use opencv::imgcodecs;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Fewest squares along each side of a board.
const MIN_SQUARES: u32 = 3;

/// Most squares along one side: far more than any printable or projectable board needs, and
/// small enough that corner ids fit OpenCV's `int` comfortably.
const MAX_SQUARES: u32 = 200;

/// Fewest pixels per square in a rendered board: below this the markers' bits blur together.
pub const MIN_PX_PER_SQUARE: u32 = 20;

/// Largest rendered image side, in pixels (keeps a typo from allocating gigabytes).
pub const MAX_RENDER_SIDE_PX: u32 = 20_000;

/// OpenCV's predefined ArUco dictionaries: name, OpenCV id, number of markers.
const DICTIONARIES: [(&str, i32, usize); 21] = [
    ("DICT_4X4_50", aruco::DICT_4X4_50, 50),
    ("DICT_4X4_100", aruco::DICT_4X4_100, 100),
    ("DICT_4X4_250", aruco::DICT_4X4_250, 250),
    ("DICT_4X4_1000", aruco::DICT_4X4_1000, 1000),
    ("DICT_5X5_50", aruco::DICT_5X5_50, 50),
    ("DICT_5X5_100", aruco::DICT_5X5_100, 100),
    ("DICT_5X5_250", aruco::DICT_5X5_250, 250),
    ("DICT_5X5_1000", aruco::DICT_5X5_1000, 1000),
    ("DICT_6X6_50", aruco::DICT_6X6_50, 50),
    ("DICT_6X6_100", aruco::DICT_6X6_100, 100),
    ("DICT_6X6_250", aruco::DICT_6X6_250, 250),
    ("DICT_6X6_1000", aruco::DICT_6X6_1000, 1000),
    ("DICT_7X7_50", aruco::DICT_7X7_50, 50),
    ("DICT_7X7_100", aruco::DICT_7X7_100, 100),
    ("DICT_7X7_250", aruco::DICT_7X7_250, 250),
    ("DICT_7X7_1000", aruco::DICT_7X7_1000, 1000),
    ("DICT_ARUCO_ORIGINAL", aruco::DICT_ARUCO_ORIGINAL, 1024),
    ("DICT_APRILTAG_16h5", aruco::DICT_APRILTAG_16h5, 30),
    ("DICT_APRILTAG_25h9", aruco::DICT_APRILTAG_25h9, 35),
    ("DICT_APRILTAG_36h10", aruco::DICT_APRILTAG_36h10, 2320),
    ("DICT_APRILTAG_36h11", aruco::DICT_APRILTAG_36h11, 587),
];

/// The names of the ArUco dictionaries a board may use, as OpenCV spells them.
pub fn dictionary_names() -> Vec<&'static str> {
    DICTIONARIES.iter().map(|(name, _, _)| *name).collect()
}

/// A ChArUco board as printed: the size of its grid, of its squares and markers, and the
/// dictionary its markers come from. Read from a TOML file such as `boards/charuco-7x5.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardSpec {
    /// Squares along the board's x axis (columns).
    pub squares_x: u32,
    /// Squares along the board's y axis (rows).
    pub squares_y: u32,
    /// Side of one chessboard square, metres.
    pub square_length_m: f64,
    /// Side of one ArUco marker (its black border included), metres.
    pub marker_length_m: f64,
    /// OpenCV's name of the marker dictionary, e.g. `DICT_5X5_100`.
    pub dictionary: String,
}

impl Default for BoardSpec {
    /// The board shipped in `boards/charuco-7x5.toml`: 7 × 5 squares of 30 mm, 22 mm markers
    /// from `DICT_5X5_100`; it fits an A4 sheet.
    fn default() -> Self {
        Self {
            squares_x: 7,
            squares_y: 5,
            square_length_m: 0.030,
            marker_length_m: 0.022,
            dictionary: "DICT_5X5_100".into(),
        }
    }
}

impl BoardSpec {
    /// Reads and validates a board config file; every error names the file.
    pub fn load(path: &Path) -> Result<Self> {
        let in_file = |problem: String| CalibError::Invalid(format!("board config {}: {problem}", path.display()));
        let text = std::fs::read_to_string(path).map_err(|e| in_file(format!("cannot read it: {e}")))?;
        let spec: Self = toml::from_str(&text).map_err(|e| in_file(e.to_string().trim_end().to_owned()))?;
        spec.validate()
            .map_err(|e| in_context(e, &format!("board config {}", path.display())))?;
        Ok(spec)
    }

    /// The spec as TOML, with a header comment saying what it is.
    pub fn to_toml(&self) -> Result<String> {
        let body = toml::to_string(self).map_err(|e| CalibError::Invalid(format!("board spec as TOML: {e}")))?;
        Ok(format!(
            "# ChArUco board for folio-calib: {}x{} squares of {} mm, {} mm markers from {}.\n\
             # Lengths are metres and must match the board as printed (measure it).\n{body}",
            self.squares_x,
            self.squares_y,
            self.square_length_m * 1000.0,
            self.marker_length_m * 1000.0,
            self.dictionary
        ))
    }

    /// Checks the grid size, the lengths and that the dictionary has enough markers.
    pub fn validate(&self) -> Result<()> {
        let invalid = |problem: String| Err(CalibError::Invalid(problem));
        for (axis, n) in [("squares_x", self.squares_x), ("squares_y", self.squares_y)] {
            if !(MIN_SQUARES..=MAX_SQUARES).contains(&n) {
                return invalid(format!("{axis} = {n}: must be between {MIN_SQUARES} and {MAX_SQUARES}"));
            }
        }
        for (what, length) in [
            ("square_length_m", self.square_length_m),
            ("marker_length_m", self.marker_length_m),
        ] {
            if !length.is_finite() || length <= 0.0 {
                return invalid(format!("{what} = {length}: must be a positive length in metres"));
            }
        }
        if self.marker_length_m >= self.square_length_m {
            return invalid(format!(
                "marker_length_m ({}) must be smaller than square_length_m ({})",
                self.marker_length_m, self.square_length_m
            ));
        }
        let available = dictionary_entry(&self.dictionary)?.2;
        if self.marker_count() > available {
            return invalid(format!(
                "a {}x{} board needs {} markers but {} has only {available}",
                self.squares_x,
                self.squares_y,
                self.marker_count(),
                self.dictionary
            ));
        }
        Ok(())
    }

    /// Markers on the board: one in every white square.
    pub fn marker_count(&self) -> usize {
        (self.squares_x as usize * self.squares_y as usize) / 2
    }

    /// Chessboard inner corners on the board, i.e. the number of ChArUco corner ids.
    pub fn corner_count(&self) -> usize {
        (self.squares_x as usize - 1) * (self.squares_y as usize - 1)
    }

    /// The OpenCV dictionary the markers come from.
    pub fn opencv_dictionary(&self) -> Result<Ptr<Dictionary>> {
        Ok(aruco::get_predefined_dictionary_i32(
            dictionary_entry(&self.dictionary)?.1,
        )?)
    }

    /// The OpenCV board (validated first).
    pub fn opencv_board(&self) -> Result<Ptr<CharucoBoard>> {
        self.validate()?;
        let dictionary = self.opencv_dictionary()?;
        // OpenCV keeps the lengths as f32; sub-micrometre rounding is far below print accuracy.
        Ok(CharucoBoard::create(
            to_i32(self.squares_x),
            to_i32(self.squares_y),
            self.square_length_m as f32,
            self.marker_length_m as f32,
            &dictionary,
        )?)
    }

    /// The chessboard inner corners in the board frame (metres), indexed by ChArUco corner id.
    pub fn corner_points(&self) -> Vec<Point3<f64>> {
        let columns = self.squares_x.saturating_sub(1);
        let rows = self.squares_y.saturating_sub(1);
        (0..rows)
            .flat_map(|row| (0..columns).map(move |column| (column, row)))
            .map(|(column, row)| {
                Point3::new(
                    f64::from(column + 1) * self.square_length_m,
                    f64::from(row + 1) * self.square_length_m,
                    0.0,
                )
            })
            .collect()
    }

    /// The size in pixels of [`Self::render`]'s image.
    pub fn render_size(&self, px_per_square: u32, margin_px: u32) -> Result<(u32, u32)> {
        self.validate()?;
        if px_per_square < MIN_PX_PER_SQUARE {
            return Err(CalibError::Invalid(format!(
                "{px_per_square} pixels per square is too few to draw the markers (at least {MIN_PX_PER_SQUARE})"
            )));
        }
        let side = |squares: u32| u64::from(squares) * u64::from(px_per_square) + 2 * u64::from(margin_px);
        let (width, height) = (side(self.squares_x), side(self.squares_y));
        if width.max(height) > u64::from(MAX_RENDER_SIDE_PX) {
            return Err(CalibError::Invalid(format!(
                "a {width}x{height} pixel board image is larger than {MAX_RENDER_SIDE_PX} pixels per side"
            )));
        }
        // Both are at most MAX_RENDER_SIDE_PX, so they fit u32.
        Ok((width as u32, height as u32))
    }

    /// A printable image of the board: 8-bit gray, `px_per_square` pixels per square, a white
    /// margin of `margin_px` around it, markers with a one-bit black border. Square edges fall
    /// on pixel boundaries, so [`Self::render_from_board`] is exact for the chessboard corners.
    pub fn render(&self, px_per_square: u32, margin_px: u32) -> Result<Mat> {
        let (width, height) = self.render_size(px_per_square, margin_px)?;
        let mut board = self.opencv_board()?;
        let mut image = Mat::default();
        board.draw(
            Size::new(to_i32(width), to_i32(height)),
            &mut image,
            to_i32(margin_px),
            1,
        )?;
        if image.typ() != core::CV_8UC1 || image.cols() != to_i32(width) || image.rows() != to_i32(height) {
            return Err(CalibError::Invalid(format!(
                "OpenCV drew a {}x{} image of type {} instead of {width}x{height} 8-bit gray",
                image.cols(),
                image.rows(),
                image.typ()
            )));
        }
        Ok(image)
    }

    /// The 2D matrix (3×3 row-major, DESIGN.md convention) taking a point `(x, y)` of the board
    /// frame, metres, to its pixel in [`Self::render`]'s image.
    pub fn render_from_board(&self, px_per_square: u32, margin_px: u32) -> Matrix3<f64> {
        let scale = f64::from(px_per_square) / self.square_length_m;
        // The square edge at x = 0 lies on the boundary between pixels margin-1 and margin,
        // i.e. at margin - 0.5 when pixel centres are integers.
        let offset = f64::from(margin_px) - 0.5;
        Matrix3::new(scale, 0.0, offset, 0.0, scale, offset, 0.0, 0.0, 1.0)
    }
}

/// Writes an image file (format from the extension, e.g. `.png`); errors name the file.
pub fn save_image(path: &Path, image: &Mat) -> Result<()> {
    let cannot = |why: String| CalibError::Invalid(format!("cannot write {}: {why}", path.display()));
    let text = path.to_str().ok_or_else(|| cannot("the path is not UTF-8".into()))?;
    match imgcodecs::imwrite(text, image, &core::Vector::new()) {
        Ok(true) => Ok(()),
        Ok(false) => Err(cannot("OpenCV could not write it (does the folder exist?)".into())),
        Err(e) => Err(cannot(e.message)),
    }
}

/// Puts `context` in front of an invalid-input error's problem (other errors pass unchanged).
pub(crate) fn in_context(error: CalibError, context: &str) -> CalibError {
    match error {
        CalibError::Invalid(problem) => CalibError::Invalid(format!("{context}: {problem}")),
        other => other,
    }
}

/// Looks a dictionary up by name; an unknown name lists the known ones.
fn dictionary_entry(name: &str) -> Result<(&'static str, i32, usize)> {
    DICTIONARIES
        .iter()
        .copied()
        .find(|(known, _, _)| *known == name)
        .ok_or_else(|| {
            CalibError::Invalid(format!(
                "unknown ArUco dictionary {name:?}; supported: {}",
                dictionary_names().join(", ")
            ))
        })
}

/// A board dimension as OpenCV's `int`; callers have bounded it by validation.
fn to_i32(value: u32) -> i32 {
    i32::try_from(value).unwrap_or(i32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_points_match_opencv() {
        let spec = BoardSpec::default();
        let board = spec.opencv_board().unwrap();
        let opencv: Vec<_> = board.chessboard_corners().iter().collect();
        let ours = spec.corner_points();
        assert_eq!(opencv.len(), ours.len());
        for (theirs, mine) in opencv.iter().zip(&ours) {
            assert!((f64::from(theirs.x) - mine.x).abs() < 1e-6 && (f64::from(theirs.y) - mine.y).abs() < 1e-6);
        }
    }

    #[test]
    fn dictionary_sizes_match_opencv() {
        for (name, id, count) in DICTIONARIES {
            let dictionary = aruco::get_predefined_dictionary_i32(id).unwrap();
            assert_eq!(dictionary.bytes_list().rows() as usize, count, "{name}");
        }
    }

    #[test]
    fn validation_names_the_problem() {
        let bad = |change: fn(&mut BoardSpec)| {
            let mut spec = BoardSpec::default();
            change(&mut spec);
            spec.validate().unwrap_err().to_string()
        };
        assert!(bad(|s| s.squares_x = 2).contains("squares_x"));
        assert!(bad(|s| s.marker_length_m = 0.03).contains("smaller"));
        assert!(bad(|s| s.square_length_m = f64::NAN).contains("square_length_m"));
        assert!(bad(|s| s.dictionary = "DICT_9X9".into()).contains("DICT_5X5_100"));
        assert!(bad(|s| s.squares_x = 41).contains("needs 102 markers"));
    }

    #[test]
    fn toml_round_trips() {
        let spec = BoardSpec::default();
        let back: BoardSpec = toml::from_str(&spec.to_toml().unwrap()).unwrap();
        assert_eq!(back, spec);
    }
}
