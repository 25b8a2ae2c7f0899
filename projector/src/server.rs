//! The overlay socket: a Unix domain socket (mode 0600) on which one console at a time sends
//! newline-delimited overlay messages. Each message is checked before it goes anywhere; a bad
//! one is answered with an error and logged, and never reaches the renderer. A second client
//! while one is connected is answered `busy` and closed.

use folio_core::overlay::{decode_message, Message, Reply, MAX_MESSAGE_BYTES, OVERLAY_PROTOCOL_VERSION};
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};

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
    /// The socket cannot be created.
    #[error("cannot listen on {path}: {source}")]
    Io {
        /// The socket path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Binds the socket at `path` with mode 0600, replacing a stale socket file left by a
/// projector that crashed.
pub fn listen(path: &Path) -> Result<UnixListener, ServerError> {
    let io = |source| ServerError::Io {
        path: path.to_owned(),
        source,
    };
    if path.exists() {
        if UnixStream::connect(path).is_ok() {
            return Err(ServerError::InUse(path.to_owned()));
        }
        std::fs::remove_file(path).map_err(io)?;
    }
    let listener = UnixListener::bind(path).map_err(io)?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).map_err(io)?;
    Ok(listener)
}

/// Accepts clients on `listener` forever (on the calling thread), passing their checked
/// messages to `sink`; returns when `sink` reports the window is gone.
pub fn serve(listener: UnixListener, sink: impl Fn(ServerEvent) -> bool + Send + Sync + 'static) {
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
            let alive = handle_client(stream, sink.as_ref());
            busy.store(false, Ordering::SeqCst);
            alive && sink(ServerEvent::ClientGone)
        });
    }
}

/// Serves one client until it disconnects or sends something unreadable; `false` when the
/// window is gone.
fn handle_client(stream: UnixStream, sink: &(dyn Fn(ServerEvent) -> bool + Send + Sync)) -> bool {
    let Ok(mut writer) = stream.try_clone() else {
        return true;
    };
    let mut reader = BufReader::new(stream);
    let mut greeted = false;
    loop {
        let mut line = Vec::new();
        let limit = MAX_MESSAGE_BYTES as u64 + 1;
        match reader.by_ref().take(limit).read_until(b'\n', &mut line) {
            Ok(0) => return true,
            Ok(_) => {}
            Err(error) => {
                tracing::warn!("overlay socket: read failed: {error}");
                return true;
            }
        }
        if line.len() > MAX_MESSAGE_BYTES {
            tracing::error!("overlay socket: message over {MAX_MESSAGE_BYTES} bytes refused; closing the connection");
            let _ = write_reply(&mut writer, &error_reply("message too long; connection closed"));
            return true;
        }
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
                    return false;
                }
                answered
                    .recv()
                    .unwrap_or_else(|_| error_reply("the projector is shutting down"))
            }
        };
        if write_reply(&mut writer, &reply).is_err() {
            return true;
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
