//! `folio-workcell [--config cell.toml]`: the virtual cell as a process. The simulated UR3
//! listens on its usual ports, the headless projector on its overlay socket, and the cell
//! port serves camera frames (lit by what the projector draws) and the person's hands, so
//! that a console connects to it as it would to a real cell. Runs until interrupted; prints
//! one JSON line with the addresses once everything listens.

use anyhow::Context;
use clap::Parser;
use folio_robot::sim::Noise;
use folio_workcell::cell_config::CellConfig;
use folio_workcell::cell_server::CellPort;
use folio_workcell::demo::standard_cell_for;
use folio_workcell::projector_link::{projector_binary, HeadlessProjector};
use folio_workcell::world::{World, WorldSettings};
use std::net::TcpListener;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

/// Run the virtual workcell.
#[derive(Parser)]
#[command(name = "folio-workcell", version, about)]
struct Cli {
    /// The cell's configuration (TOML; every key optional, see docs/operator-guide.md).
    #[arg(long)]
    config: Option<PathBuf>,
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    let config = match &cli.config {
        Some(path) => CellConfig::load(path).map_err(anyhow::Error::msg)?,
        None => CellConfig::default(),
    };
    let reference = folio_vision::images::read_bgr(&config.page.template)?;
    let (layout, page) = standard_cell_for(&reference)?;
    let world = World::start(
        layout.clone(),
        &WorldSettings {
            page,
            pieces: config.page.fragments,
            seed: config.page.seed,
            damage: config.page.damage,
            host: config.robot.host,
            ports: [
                config.robot.dashboard_port,
                config.robot.secondary_port,
                config.robot.rtde_port,
            ],
            time_scale: config.robot.time_scale,
            noise: Noise::default(),
        },
    )
    .with_context(|| format!("the world on {}", config.page.template.display()))?;
    if config.page.laid_out {
        world.lay_out();
    }
    let scratch = tempfile::tempdir().context("no temporary folder for the projector's frames")?;
    let socket = config.projector.socket_path();
    let projector = HeadlessProjector::start_at(
        &projector_binary()?,
        &socket,
        &scratch.path().join("projector-frame.png"),
        layout.projector_size,
    )?;
    let listener = TcpListener::bind(config.cell.listen)
        .with_context(|| format!("the cell port cannot listen on {}", config.cell.listen))?;
    let robot = world.sim.addresses();
    let world = Arc::new(world);
    let port = CellPort::start(
        listener,
        Arc::clone(&world),
        projector.frame_file().to_owned(),
        config.page.seed,
        Duration::from_secs(config.cell.idle_timeout_s),
    )?;
    let (stop, stopped) = std::sync::mpsc::channel();
    ctrlc::set_handler(move || {
        let _ = stop.send(());
    })
    .context("cannot catch interrupts")?;
    println!(
        "{}",
        serde_json::json!({
            "dashboard": robot.dashboard.to_string(),
            "secondary": robot.secondary.to_string(),
            "rtde": robot.rtde.to_string(),
            "cell": port.address().to_string(),
            "projector_socket": projector.socket().display().to_string(),
            "pieces": world.pieces.len(),
        })
    );
    tracing::info!(
        "folio-workcell: robot {} / {} / {}, cell port {}, projector {}",
        robot.dashboard,
        robot.secondary,
        robot.rtde,
        port.address(),
        projector.socket().display()
    );
    let _ = stopped.recv();
    tracing::info!("folio-workcell: shutting down");
    port.shut_down();
    drop(projector);
    let _ = std::fs::remove_file(&socket);
    Ok(())
}

fn main() -> ExitCode {
    folio_core::logging::init_stderr("info");
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("folio-workcell: {}", folio_core::logging::describe(error.as_ref()));
            ExitCode::FAILURE
        }
    }
}
