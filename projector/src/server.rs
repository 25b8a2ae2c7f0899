//! The overlay socket: a Unix domain socket (mode 0600) on which one console at a time sends
//! newline-delimited overlay messages. Each message is checked before it goes anywhere; a bad
//! one is answered with an error and logged, and never reaches the renderer. A second client
//! while one is connected is answered `busy` and closed.
//!
//! The one slot cannot be held by a client that stops talking: hello must begin within
//! [`Timeouts::message`] of connecting, every message (hello too) must arrive whole within
//! [`Timeouts::message`] of its first byte, and a console silent for [`Timeouts::idle`] is
//! closed. Either way the scene stays on the table;
//! `folio_core::overlay_client` reconnects on its next message.

use folio_core::overlay::{decode_message, Message, Reply, MAX_MESSAGE_BYTES, OVERLAY_PROTOCOL_VERSION};
use std::io::{BufRead, BufReader, ErrorKind, Write};
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// How long the server waits on a client.
#[derive(Debug, Clone, Copy)]
pub struct Timeouts {
    /// From connecting to hello's first byte, and from any message's first byte to its
    /// newline.
    pub message: Duration,
    /// Silence between messages after which a console is closed.
    pub idle: Duration,
}

impl Default for Timeouts {
    fn default() -> Self {
        Self {
            message: Duration::from_secs(5),
            idle: Duration::from_secs(60),
        }
    }
}

/// What the server hands to the window.
#[derive(Debug)]
pub enum ServerEvent {
    /// A checked scene, update or idle message, and where to send the answer once it is shown.
    Message(Message, mpsc::Sender<Reply>),
    /// The console went away: show the idle screen.
    ClientGone,
}

/// Why the socket cannot be opened.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// Another projector answers on the path.
    #[error("another projector is already listening on {0}")]
    InUse(PathBuf),
    /// Something other than a socket is at the path.
    #[error("{0} exists and is not a socket; choose another --socket path (it is left as it is)")]
    NotASocket(PathBuf),
    /// The socket cannot be created.
    #[error("cannot listen on {path}: {source}")]
    Io {
        /// The socket path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Binds the socket at `path` with mode 0600, replacing a stale socket left by a projector
/// that crashed; anything else at `path` is refused and kept.
pub fn listen(path: &Path) -> Result<UnixListener, ServerError> {
    let io = |source| ServerError::Io {
        path: path.to_owned(),
        source,
    };
    match std::fs::symlink_metadata(path) {
        Ok(found) if !found.file_type().is_socket() => return Err(ServerError::NotASocket(path.to_owned())),
        Ok(_) if UnixStream::connect(path).is_ok() => return Err(ServerError::InUse(path.to_owned())),
        Ok(_) => std::fs::remove_file(path).map_err(io)?,
        Err(error) if error.kind() == ErrorKind::NotFound => {}
        Err(error) => return Err(io(error)),
    }
    let listener = UnixListener::bind(path).map_err(io)?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).map_err(io)?;
    Ok(listener)
}

/// Accepts clients on `listener` forever (on the calling thread), passing their checked
/// messages to `sink`; returns when `sink` reports the window is gone.
pub fn serve(listener: UnixListener, timeouts: Timeouts, sink: impl Fn(ServerEvent) -> bool + Send + Sync + 'static) {
    let sink = Arc::new(sink);
    let busy = Arc::new(AtomicBool::new(false));
    for stream in listener.incoming() {
        let stream = match stream {
            Ok(stream) => stream,
            Err(error) => {
                tracing::warn!("overlay socket: accept failed: {error}");
                continue;
            }
        };
        if busy.swap(true, Ordering::SeqCst) {
            tracing::warn!("overlay socket: a second client was refused (one console at a time)");
            let mut stream = stream;
            let _ = write_reply(&mut stream, &Reply::Busy);
            continue;
        }
        let (sink, busy) = (Arc::clone(&sink), Arc::clone(&busy));
        std::thread::spawn(move || {
            let ended = handle_client(&stream, timeouts, sink.as_ref());
            // The slot is free before the client sees its connection close, so a console
            // that reconnects at once is not answered busy.
            busy.store(false, Ordering::SeqCst);
            drop(stream);
            match ended {
                Ended::Left => sink(ServerEvent::ClientGone),
                Ended::TimedOut => true,
                Ended::WindowGone => false,
            }
        });
    }
}

/// How a client's connection ended.
enum Ended {
    /// It disconnected or sent something unreadable: the console is gone.
    Left,
    /// It stopped talking and was closed; what it showed stays.
    TimedOut,
    /// The window closed.
    WindowGone,
}

/// What reading one line gave.
enum Line {
    /// A whole line, newline included.
    Whole(Vec<u8>),
    /// The client closed the connection or the read failed.
    Closed,
    /// Longer than [`MAX_MESSAGE_BYTES`].
    TooLong,
    /// No whole line before the deadline; whether any of it had arrived.
    TimedOut { started: bool },
}

/// Reads one line, waiting at most `first` for its first byte and `timeouts.message` from
/// then on for the rest, however slowly it trickles in.
fn read_line(reader: &mut BufReader<UnixStream>, first: Duration, timeouts: Timeouts) -> Line {
    let mut line = Vec::new();
    let mut deadline = Instant::now() + first;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() || reader.get_ref().set_read_timeout(Some(left)).is_err() {
            return Line::TimedOut {
                started: !line.is_empty(),
            };
        }
        let buffer = match reader.fill_buf() {
            Ok([]) => return Line::Closed,
            Ok(buffer) => buffer,
            Err(error) if matches!(error.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                return Line::TimedOut {
                    started: !line.is_empty(),
                }
            }
            Err(error) if error.kind() == ErrorKind::Interrupted => continue,
            Err(error) => {
                tracing::warn!("overlay socket: read failed: {error}");
                return Line::Closed;
            }
        };
        if line.is_empty() {
            deadline = Instant::now() + timeouts.message;
        }
        let (taken, whole) = match buffer.iter().position(|&b| b == b'\n') {
            Some(at) => (at + 1, true),
            None => (buffer.len(), false),
        };
        line.extend_from_slice(&buffer[..taken]);
        reader.consume(taken);
        if line.len() > MAX_MESSAGE_BYTES {
            return Line::TooLong;
        }
        if whole {
            return Line::Whole(line);
        }
    }
}

/// Serves one client until it disconnects, sends something unreadable or stops talking.
fn handle_client(stream: &UnixStream, timeouts: Timeouts, sink: &(dyn Fn(ServerEvent) -> bool + Send + Sync)) -> Ended {
    let (Ok(mut writer), Ok(read_half)) = (stream.try_clone(), stream.try_clone()) else {
        return Ended::Left;
    };
    // A client that never reads its replies cannot hold the slot either.
    if writer.set_write_timeout(Some(timeouts.message)).is_err() {
        return Ended::Left;
    }
    let mut reader = BufReader::new(read_half);
    let mut greeted = false;
    loop {
        let wait = if greeted { timeouts.idle } else { timeouts.message };
        let line = match read_line(&mut reader, wait, timeouts) {
            Line::Whole(line) => line,
            Line::Closed => return Ended::Left,
            Line::TooLong => {
                tracing::error!(
                    "overlay socket: message over {MAX_MESSAGE_BYTES} bytes refused; closing the connection"
                );
                let _ = write_reply(&mut writer, &error_reply("message too long; connection closed"));
                return Ended::Left;
            }
            Line::TimedOut { started } => {
                let why = match (started, greeted) {
                    (true, _) => format!("a message did not arrive whole within {:?}", timeouts.message),
                    (false, false) => format!("no hello within {:?} of connecting", timeouts.message),
                    (false, true) => format!("silent for {:?}", timeouts.idle),
                };
                // No reply: a console's next message would read it as the answer to itself.
                tracing::warn!("overlay socket: {why}; closing the connection (the scene stays)");
                return Ended::TimedOut;
            }
        };
        let reply = match decode_message(&line) {
            Err(error) => {
                tracing::error!("overlay socket: {error}");
                error_reply(&error.to_string())
            }
            Ok(Message::Hello { client, .. }) => {
                greeted = true;
                tracing::info!("overlay socket: {client} connected (protocol {OVERLAY_PROTOCOL_VERSION})");
                Reply::Ok
            }
            Ok(_) if !greeted => error_reply("say hello first: {\"type\": \"hello\", \"protocol\": 1, ...}"),
            Ok(message) => {
                let (answer, answered) = mpsc::channel();
                if !sink(ServerEvent::Message(message, answer)) {
                    return Ended::WindowGone;
                }
                answered
                    .recv()
                    .unwrap_or_else(|_| error_reply("the projector is shutting down"))
            }
        };
        if write_reply(&mut writer, &reply).is_err() {
            return Ended::Left;
        }
    }
}

fn error_reply(message: &str) -> Reply {
    Reply::Error {
        message: message.to_owned(),
    }
}

fn write_reply(stream: &mut UnixStream, reply: &Reply) -> std::io::Result<()> {
    let mut line = serde_json::to_string(reply).map_err(std::io::Error::other)?;
    line.push('\n');
    stream.write_all(line.as_bytes())
}
