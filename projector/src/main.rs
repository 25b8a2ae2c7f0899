//! `folio-projector`: renders the overlay scene. Today it renders headless, to a PNG file, through the same
//! pipeline the fullscreen window will use.

use anyhow::Context;
use clap::Parser;
use folio_core::overlay::Scene;
use folio_projector::render::Headless;
use std::path::PathBuf;
use std::process::ExitCode;

/// Draw Folio's guidance overlay.
#[derive(Parser)]
#[command(name = "folio-projector", version, about)]
struct Cli {
    /// Render one scene to an image instead of a window.
    #[arg(long, requires_all = ["scene", "out"])]
    headless: bool,
    /// The scene file (JSON, the overlay protocol's scene).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Where to write the PNG.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Projector width, pixels.
    #[arg(long, default_value_t = 1920)]
    width: u32,
    /// Projector height, pixels.
    #[arg(long, default_value_t = 1080)]
    height: u32,
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let (true, Some(scene_path), Some(out)) = (cli.headless, cli.scene, cli.out) else {
        anyhow::bail!("only --headless rendering is built so far: give --headless --scene S.json --out F.png");
    };
    anyhow::ensure!(
        (16..=8192).contains(&cli.width) && (16..=8192).contains(&cli.height),
        "--width and --height must be 16 to 8192 pixels"
    );
    let text = std::fs::read_to_string(&scene_path).with_context(|| format!("cannot read {}", scene_path.display()))?;
    let scene: Scene =
        serde_json::from_str(&text).with_context(|| format!("{} is not a scene", scene_path.display()))?;
    scene
        .validate()
        .with_context(|| format!("{} cannot be drawn", scene_path.display()))?;
    let mut renderer = Headless::new(cli.width, cli.height)?;
    let frame = renderer.render(&scene)?;
    frame.save_png(&out)?;
    tracing::info!("wrote {} ({}x{})", out.display(), cli.width, cli.height);
    Ok(())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("folio-projector: {error:#}");
            ExitCode::FAILURE
        }
    }
}
