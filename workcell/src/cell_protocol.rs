//! The protocol of the `folio-workcell` process's cell port (TCP): the camera's frames, and
//! what a person at a real table would do by hand (mount the calibration target, dim the
//! lamps, empty the envelope, put a piece down), with the world's truth for tests.
//!
//! One request line, one reply. Requests: `GRAB`, `DESIGN`, `TRUTH`, `TARGET ON` | `TARGET OFF`,
//! `LIGHT <share 0..1>`, `LAYOUT`, `HAND <piece> <x m> <y m> <yaw rad>` (table frame),
//! `MOVE <from x m> <from y m> <to x m> <to y m> <turn rad>` (the piece lying at `from`, as a
//! person guided by the projector moves it).
//! Replies: `FRAME <width> <height>` followed by width × height × 3 bytes of BGR, `OK`,
//! `OK <json>` (to `DESIGN`: a `calibrate::CellDesign`; to `TRUTH`: a [`CellTruth`]), or
//! `ERR <reason>`.

use crate::pipeline::HandMove;
use folio_core::Similarity2;
use serde::{Deserialize, Serialize};

/// The cell port `folio-workcell` listens on unless configured otherwise.
pub const DEFAULT_CELL_PORT: u16 = 30100;

/// The longest request line, newline included; a longer one ends the connection.
pub const MAX_REQUEST_BYTES: usize = 256;

/// The longest reply line a client reads (the truth of a page of many pieces).
pub const MAX_REPLY_BYTES: usize = 1 << 20;

/// One request to the cell.
#[derive(Debug, Clone, PartialEq)]
pub enum CellRequest {
    /// A camera frame of the cell as it is now.
    Grab,
    /// The cell's design, which calibration starts from.
    Design,
    /// Where every piece lies, by the truth.
    Truth,
    /// Mount (true) or take off (false) the calibration target on the tool.
    Target(bool),
    /// The room's lamps as a share of the working light, 0 to 1.
    Light(f64),
    /// Empty the envelope: the pieces lie in the detection area.
    LayOut,
    /// Put a piece down by hand: its centroid at `x`, `y` (table metres), turned `yaw`.
    Hand {
        /// The piece, in the world's order.
        piece: usize,
        /// Centroid x, table metres.
        x: f64,
        /// Centroid y, table metres.
        y: f64,
        /// Its picture's x axis from the table's, radians.
        yaw: f64,
    },
    /// Move the piece lying at `from_m` as a person would: its centroid to `to_m`, turned.
    Move(HandMove),
}

impl CellRequest {
    /// The request in a line, or what is wrong with it.
    pub fn parse(line: &str) -> Result<Self, String> {
        let words: Vec<&str> = line.split_whitespace().collect();
        let number = |text: &str| -> Result<f64, String> {
            text.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("{text:?} is not a finite number"))
        };
        match words.as_slice() {
            ["GRAB"] => Ok(Self::Grab),
            ["DESIGN"] => Ok(Self::Design),
            ["TRUTH"] => Ok(Self::Truth),
            ["TARGET", "ON"] => Ok(Self::Target(true)),
            ["TARGET", "OFF"] => Ok(Self::Target(false)),
            ["LIGHT", share] => {
                let share = number(share)?;
                if (0.0..=1.0).contains(&share) {
                    Ok(Self::Light(share))
                } else {
                    Err(format!("light {share} is outside 0 to 1"))
                }
            }
            ["LAYOUT"] => Ok(Self::LayOut),
            ["HAND", piece, x, y, yaw] => Ok(Self::Hand {
                piece: piece.parse().map_err(|_| format!("{piece:?} is not a piece number"))?,
                x: number(x)?,
                y: number(y)?,
                yaw: number(yaw)?,
            }),
            ["MOVE", x0, y0, x1, y1, turn] => Ok(Self::Move(HandMove {
                from_m: [number(x0)?, number(y0)?],
                to_m: [number(x1)?, number(y1)?],
                turn_rad: number(turn)?,
            })),
            _ => Err(format!(
                "unknown request {:?} (GRAB, DESIGN, TRUTH, TARGET ON|OFF, LIGHT s, LAYOUT, HAND k x y yaw, MOVE x0 y0 x1 y1 turn)",
                line.trim()
            )),
        }
    }

    /// The request as its line, without the newline.
    pub fn line(&self) -> String {
        match self {
            Self::Grab => "GRAB".into(),
            Self::Design => "DESIGN".into(),
            Self::Truth => "TRUTH".into(),
            Self::Target(on) => format!("TARGET {}", if *on { "ON" } else { "OFF" }),
            Self::Light(share) => format!("LIGHT {share}"),
            Self::LayOut => "LAYOUT".into(),
            Self::Hand { piece, x, y, yaw } => format!("HAND {piece} {x} {y} {yaw}"),
            Self::Move(HandMove { from_m, to_m, turn_rad }) => {
                format!("MOVE {} {} {} {} {turn_rad}", from_m[0], from_m[1], to_m[0], to_m[1])
            }
        }
    }
}

/// Where the pieces lie, by the world's truth: for scoring only, never for the pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellTruth {
    /// The page's size in the world, pixels.
    pub page_px: [u32; 2],
    /// Metres on paper per page pixel.
    pub metres_per_page_px: f64,
    /// Every piece, in the world's order.
    pub pieces: Vec<PieceTruth>,
}

/// One piece's truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PieceTruth {
    /// Its picture's pixels to page pixels: where it belongs on the page.
    pub page_t_piece: Similarity2,
    /// Its picture's pixels to table metres: where it lies now.
    pub table_t_piece: Similarity2,
    /// Its centroid in its picture, pixels.
    pub centroid_px: [f64; 2],
    /// Its height above the table, metres (above 0 only while the gripper holds it).
    pub height_m: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_request_reads_back_from_its_line_and_bad_ones_say_why() {
        let requests = [
            CellRequest::Grab,
            CellRequest::Design,
            CellRequest::Truth,
            CellRequest::Target(true),
            CellRequest::Target(false),
            CellRequest::Light(0.25),
            CellRequest::LayOut,
            CellRequest::Hand {
                piece: 3,
                x: 0.41,
                y: -0.02,
                yaw: 1.5,
            },
        ];
        for request in requests {
            assert_eq!(CellRequest::parse(&request.line()), Ok(request));
        }
        for (bad, says) in [
            ("LIGHT 1.5", "outside 0 to 1"),
            ("LIGHT NaN", "finite"),
            ("HAND x 0 0 0", "piece number"),
            ("HAND 1 0 0", "unknown request"),
            ("DANCE", "unknown request"),
        ] {
            let error = CellRequest::parse(bad).unwrap_err();
            assert!(error.contains(says), "{bad}: {error}");
        }
    }
}
