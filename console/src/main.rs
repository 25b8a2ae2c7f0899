//! `folio`: the command line of the Folio reconstruction system. With no subcommand it opens
//! the operator console (`folio::tui`, over `--config FILE`); the batch subcommands each
//! parse their arguments, run a library job and show its result:
//! `locate` (where do these fragments belong in the template?), `bench` (the damaged-fragment
//! robustness benchmark; `bench robot`, the robot's placement repeatability; `bench segment`,
//! segmentation), `segment` (find the fragments in a camera image), `tear` (test fragments
//! with ground truth), `score` (locate runs against that truth) and `methods` (what is built).
//! Machine output goes to stdout, logs and progress bars to stderr.

mod bench_command;
mod console_bench_command;
mod demo_command;
mod job_bar;
mod locate_command;
mod robot_bench_command;
mod score_command;
mod segment_bench_command;
mod segment_command;
mod siblings;
mod soak_bench_command;
mod tear_command;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "folio",
    version,
    about = "Put torn documents back together: locate fragments in a template, benchmark matchers"
)]
struct Cli {
    /// A session's configuration, over `~/.config/folio/config.toml` (the console only).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Locate fragment images in a template; prints one JSON object per fragment.
    Locate(locate_command::LocateArgs),
    /// Run the damaged-fragment robustness benchmark (or, `bench robot`, the robot's placement
    /// repeatability) and write a report folder.
    Bench(bench_command::BenchArgs),
    /// Find the fragments lying in a camera image; writes a cut-out per fragment and
    /// fragments.json.
    Segment(segment_command::SegmentArgs),
    /// Tear fragments from a page digitally, with their ground truth (test data for `locate`).
    Tear(tear_command::TearArgs),
    /// Score runs of `locate` against the truth `tear` wrote: fragments within 8 px, median ms.
    Score(score_command::ScoreArgs),
    /// Run a whole reconstruction on the virtual workcell; writes its pictures and placements
    /// and prints one JSON line.
    Demo(demo_command::DemoArgs),
    /// List the localisation methods this build provides.
    Methods,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let Some(command) = cli.command else {
        return console(cli.config);
    };
    // The robot crate logs every pick and program at info level, and the simulator that
    // `bench robot` runs in this process logs as a controller would (every client that hangs
    // up); what goes wrong reaches the console as the executor's errors.
    folio_core::logging::init_stderr("info,folio_robot=warn,folio_robot::sim=error");
    let result = match command {
        Command::Locate(args) => locate_command::run(args),
        Command::Demo(args) => demo_command::run(args),
        Command::Bench(args) => bench_command::run(args),
        Command::Segment(args) => segment_command::run(args),
        Command::Tear(args) => tear_command::run(args),
        Command::Score(args) => score_command::run(args),
        Command::Methods => {
            for method in folio_vision::available_methods() {
                let default = if method.name() == folio_vision::DEFAULT_METHOD {
                    " (default)"
                } else {
                    ""
                };
                println!("{}{default}: {}", method.name(), method.summary());
            }
            Ok(ExitCode::SUCCESS)
        }
    };
    match result {
        Ok(code) => code,
        Err(error) => {
            eprintln!("folio: {}", folio_core::logging::describe(error.as_ref()));
            ExitCode::FAILURE
        }
    }
}

/// `folio` with no subcommand: the operator console on the layered configuration.
fn console(session_file: Option<PathBuf>) -> ExitCode {
    if let Some(path) = &session_file {
        if !path.is_file() {
            eprintln!("folio: {}: no such configuration file", path.display());
            return ExitCode::FAILURE;
        }
    }
    let files: Vec<PathBuf> = folio::config::user_config_path()
        .into_iter()
        .chain(session_file)
        .collect();
    let outcome = folio::config::ConsoleConfig::load_layered(&files).and_then(folio::tui::run);
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(why) => {
            eprintln!("folio: {why}");
            ExitCode::FAILURE
        }
    }
}
