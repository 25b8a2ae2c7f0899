//! The cell port's server (`crate::cell_protocol`): each client's requests answered on a
//! thread of its own, frames rendered one at a time, through the simulator's server
//! lifecycle so that shutting down closes every connection and joins every thread.

use crate::calibrate::CellDesign;
use crate::camera_source::WorkcellCamera;
use crate::cell_protocol::{CellRequest, MAX_REQUEST_BYTES};
use crate::world::World;
use folio_robot::sim::serving::{ClosesOnDrop, Servers};
use folio_vision::frame_source::FrameSource;
use nalgebra::Point2;
use opencv::core::Mat;
use opencv::prelude::*;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How long a reply may take to be taken by a client before its connection is closed.
const WRITE_TIMEOUT: Duration = Duration::from_secs(30);

/// What every client's thread shares.
struct Cell {
    world: Arc<World>,
    projector_frame: PathBuf,
    /// The noise seed of the next frame; the lock also keeps renders one at a time, since
    /// each uses every core.
    next_seed: Mutex<u64>,
}

/// The running cell port.
pub struct CellPort {
    address: SocketAddr,
    servers: Servers,
}

impl CellPort {
    /// Serves `world` on `listener`: frames lit by the projector frame in `projector_frame`,
    /// noise from `seed` on; a client silent for `idle` is let go.
    pub fn start(
        listener: TcpListener,
        world: Arc<World>,
        projector_frame: PathBuf,
        seed: u64,
        idle: Duration,
    ) -> std::io::Result<Self> {
        let address = listener.local_addr()?;
        let cell = Arc::new(Cell {
            world,
            projector_frame,
            next_seed: Mutex::new(seed),
        });
        let mut servers = Servers::new();
        let lifecycle = servers.lifecycle();
        servers.spawn(address, move || {
            lifecycle.accept("cell", listener, |stream, closes: ClosesOnDrop| {
                let cell = Arc::clone(&cell);
                vec![std::thread::spawn(move || {
                    let _closes = closes;
                    if let Err(error) = converse(stream, &cell, idle) {
                        tracing::info!("cell client left: {error}");
                    }
                })]
            });
        });
        Ok(Self { address, servers })
    }

    /// Where it listens.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Closes every connection and joins every thread.
    pub fn shut_down(self) {
        self.servers.shut_down();
    }
}

fn converse(stream: TcpStream, cell: &Cell, idle: Duration) -> std::io::Result<()> {
    stream.set_read_timeout(Some(idle))?;
    stream.set_write_timeout(Some(WRITE_TIMEOUT))?;
    stream.set_nodelay(true)?;
    let mut writer = stream.try_clone()?;
    let mut reader = BufReader::new(stream).take(0);
    loop {
        let mut line = Vec::new();
        reader.set_limit(MAX_REQUEST_BYTES as u64 + 1);
        if reader.read_until(b'\n', &mut line)? == 0 {
            return Ok(());
        }
        if line.len() > MAX_REQUEST_BYTES {
            writer.write_all(format!("ERR a request is at most {MAX_REQUEST_BYTES} bytes\n").as_bytes())?;
            return Ok(());
        }
        let reply = match CellRequest::parse(&String::from_utf8_lossy(&line)) {
            Ok(request) => answer(&request, cell),
            Err(reason) => Reply::Line(format!("ERR {reason}")),
        };
        match reply {
            Reply::Line(line) => writer.write_all(format!("{line}\n").as_bytes())?,
            Reply::Frame(frame) => send_frame(&mut writer, &frame)?,
        }
    }
}

/// What a request is answered with.
enum Reply {
    /// One line (`OK`, `OK <json>` or `ERR <reason>`), without its newline.
    Line(String),
    /// A camera frame, sent as its header line and its pixels.
    Frame(Mat),
}

fn grab(cell: &Cell) -> Result<Mat, String> {
    let mut seed = cell.next_seed.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    *seed = seed.wrapping_add(1);
    let mut camera = WorkcellCamera::new(&cell.world, cell.projector_frame.clone(), *seed);
    match camera.grab() {
        Ok(Some(frame)) => Ok(frame),
        Ok(None) => Err("the camera gave no frame".into()),
        Err(error) => Err(error.to_string().replace('\n', " ")),
    }
}

fn send_frame(writer: &mut TcpStream, frame: &Mat) -> std::io::Result<()> {
    let bytes = frame
        .data_bytes()
        .map_err(|e| std::io::Error::other(format!("the frame's pixels: {e}")))?;
    writer.write_all(format!("FRAME {} {}\n", frame.cols(), frame.rows()).as_bytes())?;
    writer.write_all(bytes)
}

/// `OK` and `value`'s JSON, or why it cannot be written.
fn ok_json(value: &impl serde::Serialize, what: &str) -> String {
    match serde_json::to_string(value) {
        Ok(json) => format!("OK {json}"),
        Err(error) => format!("ERR {what}: {error}"),
    }
}

/// The reply to one request.
fn answer(request: &CellRequest, cell: &Cell) -> Reply {
    let world = &cell.world;
    Reply::Line(match request {
        CellRequest::Grab => {
            return match grab(cell) {
                Ok(frame) => Reply::Frame(frame),
                Err(reason) => Reply::Line(format!("ERR {reason}")),
            }
        }
        CellRequest::Design => ok_json(&CellDesign::of(&world.layout), "the design"),
        CellRequest::Truth => ok_json(&world.truth(), "the truth"),
        CellRequest::Target(mounted) => {
            world.mount_target(*mounted);
            "OK".into()
        }
        CellRequest::Light(share) => {
            world.set_room_light(*share);
            "OK".into()
        }
        CellRequest::LayOut => {
            world.lay_out();
            "OK".into()
        }
        CellRequest::Hand { piece, x, y, yaw } => {
            let centre = Point2::new(*x, *y);
            if *piece >= world.pieces.len() {
                format!("ERR there is no piece {piece} (the page has {})", world.pieces.len())
            } else if world.table_h_piece(*piece).is_none() {
                "ERR the pieces are still in their envelope (LAYOUT first)".into()
            } else if world.held_piece() == Some(*piece) {
                format!("ERR the gripper holds piece {piece}")
            } else if !world.layout.felt.contains(centre) {
                format!("ERR ({x}, {y}) m is not on the felt")
            } else {
                world.put_piece(*piece, centre, *yaw);
                "OK".into()
            }
        }
        CellRequest::Move(shown) => {
            let [x, y] = shown.to_m;
            match world.piece_at_table(Point2::new(shown.from_m[0], shown.from_m[1])) {
                None => format!("ERR no piece lies at ({}, {}) m", shown.from_m[0], shown.from_m[1]),
                Some(_) if !world.layout.felt.contains(Point2::new(x, y)) => {
                    format!("ERR ({x}, {y}) m is not on the felt")
                }
                Some(piece) => match world.move_piece(piece, shown) {
                    Ok(()) => "OK".into(),
                    Err(error) => format!("ERR {error}"),
                },
            }
        }
    })
}
