//! The projector without a window, for the virtual workcell: scenes from the overlay socket
//! are drawn offscreen by the same renderer, and each frame is written to a PNG file (a whole
//! file replaces the old one by rename) before the console hears `ok`, so that whoever reads
//! the file after the reply sees the frame the scene makes. The simulated camera adds that
//! frame's light to what it sees.

use crate::render::Headless;
use crate::server::{self, ServerEvent, Timeouts};
use crate::showing::{apply_message, idle_scene};
use folio_core::overlay::{Message, Reply, Scene};
use std::os::unix::net::UnixListener;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Serves `listener` forever, drawing each scene with `renderer` into `out`; starts by
/// writing `scene` (or the idle screen).
pub fn serve_to_file(
    listener: UnixListener,
    timeouts: Timeouts,
    renderer: Headless,
    scene: Option<Scene>,
    out: PathBuf,
) -> anyhow::Result<()> {
    let mut state = (renderer, scene.unwrap_or_else(idle_scene));
    write_frame(&mut state.0, &state.1, &out)?;
    tracing::info!("projecting headless into {}", out.display());
    let state = Mutex::new(state);
    server::serve(listener, timeouts, move |event| {
        let Ok(mut guard) = state.lock() else {
            return false;
        };
        let (renderer, scene) = &mut *guard;
        let (message, reply) = match event {
            ServerEvent::Message(message, reply) => (message, Some(reply)),
            ServerEvent::ClientGone => (Message::Idle, None),
        };
        let mut next = scene.clone();
        let answer = match apply_message(&mut next, message)
            .map_err(|e| e.to_string())
            .and_then(|()| write_frame(renderer, &next, &out).map_err(|e| format!("drawing failed: {e:#}")))
        {
            Ok(()) => {
                *scene = next;
                Reply::Ok
            }
            Err(message) => {
                tracing::error!("overlay update refused: {message}");
                Reply::Error { message }
            }
        };
        if let Some(reply) = reply {
            let _ = reply.send(answer);
        }
        true
    });
    Ok(())
}

/// Draws `scene` and replaces `out` with the frame.
fn write_frame(renderer: &mut Headless, scene: &Scene, out: &Path) -> anyhow::Result<()> {
    let frame = renderer.render(scene)?;
    let partial = out.with_extension("png.partial");
    frame.save_png(&partial)?;
    std::fs::rename(&partial, out).map_err(|e| anyhow::anyhow!("cannot replace {}: {e}", out.display()))
}
