//! The client of a `folio-workcell` process's cell port (`crate::cell_protocol`): its camera
//! as a frame source, and the hands of the person at the table. A broken connection is an
//! error naming the address; the next request connects afresh, so a restarted cell is
//! picked up by itself.

use crate::calibrate::{CellDesign, CellPerson};
use crate::cell_protocol::{CellRequest, CellTruth, MAX_REPLY_BYTES};
use crate::pipeline::HandMove;
use crate::WorkcellError;
use folio_core::image_limits::max_image_pixels;
use folio_vision::frame_source::FrameSource;
use folio_vision::VisionError;
use opencv::core::{Mat, CV_8UC3};
use opencv::prelude::*;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// How long connecting may take.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// How long a reply may take: a frame is rendered on demand, which takes seconds in a debug
/// build on two cores.
const REPLY_TIMEOUT: Duration = Duration::from_secs(60);

/// A `folio-workcell` process, reached at its cell port.
pub struct RemoteCell {
    address: SocketAddr,
    connection: Option<BufReader<TcpStream>>,
}

impl RemoteCell {
    /// The cell at `address`; nothing is connected until the first request.
    pub fn new(address: SocketAddr) -> Self {
        Self {
            address,
            connection: None,
        }
    }

    /// The cell's design, which calibration starts from.
    pub fn design(&mut self) -> Result<CellDesign, WorkcellError> {
        let json = self.request(&CellRequest::Design)?;
        serde_json::from_str(&json).map_err(|e| self.failure(format!("its design is not readable: {e}")))
    }

    /// Where every piece lies, by the world's truth (for scoring).
    pub fn truth(&mut self) -> Result<CellTruth, WorkcellError> {
        let json = self.request(&CellRequest::Truth)?;
        serde_json::from_str(&json).map_err(|e| self.failure(format!("its truth is not readable: {e}")))
    }

    /// Mounts (true) or takes off (false) the calibration target on the tool.
    pub fn mount_target(&mut self, mounted: bool) -> Result<(), WorkcellError> {
        self.request(&CellRequest::Target(mounted)).map(drop)
    }

    /// Sets the room's lamps to `share` of the working light (0 to 1).
    pub fn set_room_light(&mut self, share: f64) -> Result<(), WorkcellError> {
        self.request(&CellRequest::Light(share)).map(drop)
    }

    /// Empties the envelope onto the detection area.
    pub fn lay_out(&mut self) -> Result<(), WorkcellError> {
        self.request(&CellRequest::LayOut).map(drop)
    }

    /// Puts piece `piece` down by hand, its centroid at (`x`, `y`) table metres, turned `yaw`.
    pub fn hand_place(&mut self, piece: usize, x: f64, y: f64, yaw: f64) -> Result<(), WorkcellError> {
        self.request(&CellRequest::Hand { piece, x, y, yaw }).map(drop)
    }

    /// Moves the piece lying at `shown.from_m` by hand, as the projector guides a person.
    pub fn hand_move(&mut self, shown: &HandMove) -> Result<(), WorkcellError> {
        self.request(&CellRequest::Move(*shown)).map(drop)
    }

    fn failure(&self, problem: String) -> WorkcellError {
        WorkcellError::Cell(format!("the cell at {}: {problem}", self.address))
    }

    /// Sends one request and returns what follows `OK` in its reply line.
    fn request(&mut self, request: &CellRequest) -> Result<String, WorkcellError> {
        let line = self.exchange(request)?;
        match line.split_once(' ').map_or((line.as_str(), ""), |(a, b)| (a, b)) {
            ("OK", rest) => Ok(rest.to_owned()),
            ("ERR", reason) => Err(self.failure(format!("{} refused: {reason}", request.line()))),
            _ => Err(self.lost(format!("an unexpected reply {:?}", clip(&line)))),
        }
    }

    /// Sends `request` and reads its reply line; any failure drops the connection.
    fn exchange(&mut self, request: &CellRequest) -> Result<String, WorkcellError> {
        let mut connection = match self.connection.take() {
            Some(connection) => connection,
            None => self.connect()?,
        };
        let sent = connection
            .get_mut()
            .write_all(format!("{}\n", request.line()).as_bytes());
        if let Err(error) = sent {
            return Err(self.lost(format!("sending {}: {error}", request.line())));
        }
        let mut line = Vec::new();
        let read = (&mut connection)
            .take(MAX_REPLY_BYTES as u64 + 1)
            .read_until(b'\n', &mut line);
        match read {
            Ok(0) => Err(self.lost("it closed the connection".into())),
            Ok(_) if line.len() > MAX_REPLY_BYTES || !line.ends_with(b"\n") => {
                Err(self.lost(format!("a reply longer than {MAX_REPLY_BYTES} bytes")))
            }
            Ok(_) => {
                self.connection = Some(connection);
                Ok(String::from_utf8_lossy(&line).trim_end().to_owned())
            }
            Err(error) => Err(self.lost(format!("no reply to {}: {error}", request.line()))),
        }
    }

    fn connect(&self) -> Result<BufReader<TcpStream>, WorkcellError> {
        let stream = TcpStream::connect_timeout(&self.address, CONNECT_TIMEOUT)
            .map_err(|e| self.failure(format!("cannot connect: {e}")))?;
        let configured = stream
            .set_read_timeout(Some(REPLY_TIMEOUT))
            .and_then(|()| stream.set_write_timeout(Some(REPLY_TIMEOUT)))
            .and_then(|()| stream.set_nodelay(true));
        configured.map_err(|e| self.failure(format!("cannot set up the connection: {e}")))?;
        Ok(BufReader::new(stream))
    }

    fn lost(&mut self, problem: String) -> WorkcellError {
        self.connection = None;
        self.failure(format!("{problem} (the next request connects again)"))
    }

    /// Reads a frame's pixels after its header line.
    fn frame(&mut self, header: &str) -> Result<Mat, WorkcellError> {
        let size: Vec<i32> = header
            .strip_prefix("FRAME ")
            .map(|rest| rest.split(' ').filter_map(|n| n.parse().ok()).collect())
            .unwrap_or_default();
        let &[width, height] = size.as_slice() else {
            return Err(self.lost(format!("an unexpected reply {:?}", clip(header))));
        };
        let limit = max_image_pixels().map_err(|e| self.failure(e.to_string()))?;
        let pixels = u64::try_from(width).unwrap_or(0) * u64::try_from(height).unwrap_or(0);
        if pixels == 0 || pixels > limit {
            return Err(self.lost(format!("a frame of {width}×{height}, outside 1 to {limit} pixels")));
        }
        let mut frame = Mat::new_rows_cols_with_default(height, width, CV_8UC3, opencv::core::Scalar::all(0.0))?;
        let Some(mut connection) = self.connection.take() else {
            return Err(self.lost("the connection closed before the frame".into()));
        };
        let bytes = frame.data_bytes_mut()?;
        match connection.read_exact(bytes) {
            Ok(()) => {
                self.connection = Some(connection);
                Ok(frame)
            }
            Err(error) => Err(self.lost(format!("the frame broke off: {error}"))),
        }
    }
}

impl CellPerson for RemoteCell {
    fn mount_target(&mut self, mounted: bool) -> Result<(), WorkcellError> {
        RemoteCell::mount_target(self, mounted)
    }

    fn set_room_light(&mut self, share: f64) -> Result<(), WorkcellError> {
        RemoteCell::set_room_light(self, share)
    }
}

/// The start of a reply, for a message.
fn clip(line: &str) -> String {
    line.chars().take(80).collect()
}

impl FrameSource for RemoteCell {
    fn describe(&self) -> String {
        format!("the workcell's camera at {}", self.address)
    }

    fn grab(&mut self) -> Result<Option<Mat>, VisionError> {
        let frame = self.exchange(&CellRequest::Grab).and_then(|header| {
            if let Some(reason) = header.strip_prefix("ERR ") {
                return Err(self.failure(format!("GRAB refused: {reason}")));
            }
            self.frame(&header)
        });
        frame.map(Some).map_err(|error| VisionError::FrameSource {
            source_name: self.describe(),
            problem: error.to_string(),
        })
    }
}
