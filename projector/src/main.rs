//! `folio-projector`: draws an overlay scene fullscreen on the projector, or renders it headless
//! to a PNG through the same pipeline.

use anyhow::Context;
use clap::Parser;
use folio_core::bounded_read::read_at_most;
use folio_core::overlay::{Scene, MAX_MESSAGE_BYTES};
use folio_projector::headless_server::serve_to_file;
use folio_projector::render::Headless;
use folio_projector::server::{self, Timeouts};
use folio_projector::window::run_fullscreen;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Draw Folio's guidance overlay.
#[derive(Parser)]
#[command(name = "folio-projector", version, about)]
struct Cli {
    /// Render to an image instead of a window: the --scene once, or (with --socket) every
    /// scene a console sends, each frame replacing the --out file before the console's reply.
    #[arg(long, requires = "out")]
    headless: bool,
    /// A scene file (JSON, the overlay protocol's scene) to show; required with --headless.
    #[arg(long, required_unless_present = "socket")]
    scene: Option<PathBuf>,
    /// The overlay socket to listen on (created with mode 0600) for the console's scenes.
    #[arg(long)]
    socket: Option<PathBuf>,
    /// Where to write the PNG (with --headless).
    #[arg(long, requires = "headless")]
    out: Option<PathBuf>,
    /// The monitor to draw on fullscreen (0: the first).
    #[arg(long, default_value_t = 0)]
    monitor: usize,
    /// With --socket: seconds a console may stay silent before it is closed (the scene stays,
    /// and the console reconnects on its next message).
    #[arg(long, default_value_t = 60.0, requires = "socket")]
    idle_timeout_s: f64,
    /// With --socket: seconds from connecting to the first byte of hello, and from a
    /// message's first byte to its end.
    #[arg(long, default_value_t = 5.0, requires = "socket")]
    message_timeout_s: f64,
    /// Frame width with --headless, pixels.
    #[arg(long, default_value_t = 1920)]
    width: u32,
    /// Frame height with --headless, pixels.
    #[arg(long, default_value_t = 1080)]
    height: u32,
}

fn read_scene(path: &Path) -> anyhow::Result<Scene> {
    // A scene file may be as long as a message.
    let contents =
        read_at_most(path, MAX_MESSAGE_BYTES as u64).with_context(|| format!("cannot read {}", path.display()))?;
    let scene: Scene =
        serde_json::from_slice(&contents).with_context(|| format!("{} is not a scene", path.display()))?;
    scene
        .validate()
        .with_context(|| format!("{} cannot be drawn", path.display()))?;
    Ok(scene)
}

/// A timeout flag as a duration: 0.1 s to a day.
fn seconds(value: f64, flag: &str) -> anyhow::Result<Duration> {
    anyhow::ensure!(
        (0.1..=86_400.0).contains(&value),
        "{flag} must be 0.1 to 86400 seconds, not {value}"
    );
    Ok(Duration::from_secs_f64(value))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let scene = cli.scene.as_deref().map(read_scene).transpose()?;
    let timeouts = || -> anyhow::Result<Timeouts> {
        Ok(Timeouts {
            message: seconds(cli.message_timeout_s, "--message-timeout-s")?,
            idle: seconds(cli.idle_timeout_s, "--idle-timeout-s")?,
        })
    };
    let Some(out) = cli.out.clone() else {
        let socket = match cli.socket.as_deref() {
            Some(path) => Some((server::listen(path)?, timeouts()?)),
            None => None,
        };
        return run_fullscreen(scene, cli.monitor, socket);
    };
    anyhow::ensure!(
        (16..=8192).contains(&cli.width) && (16..=8192).contains(&cli.height),
        "--width and --height must be 16 to 8192 pixels"
    );
    let mut renderer = Headless::new(cli.width, cli.height)?;
    if let Some(socket) = cli.socket.as_deref() {
        let listener = server::listen(socket)?;
        return serve_to_file(listener, timeouts()?, renderer, scene, out);
    }
    let Some(scene) = &scene else {
        anyhow::bail!("--headless needs --scene or --socket");
    };
    let frame = renderer.render(scene)?;
    frame.save_png(&out)?;
    tracing::info!("wrote {} ({}x{})", out.display(), cli.width, cli.height);
    Ok(())
}

fn main() -> ExitCode {
    folio_core::logging::init_stderr("info");
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("folio-projector: {}", folio_core::logging::describe(error.as_ref()));
            ExitCode::FAILURE
        }
    }
}
