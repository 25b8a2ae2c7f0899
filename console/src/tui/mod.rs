//! The operator console: one event loop on the UI thread that reads keys, takes the
//! worker's events, and redraws; the panes draw the [`app::App`]; every long job runs on the
//! worker (`worker`). The terminal is given back as it was on every way out, a panic
//! included; the log goes to a file and the log pane, never to the terminal under the UI.

pub mod app;
pub mod images;
pub mod keys;
pub mod log_sink;
pub mod panes;
pub mod worker;

use crate::config::ConsoleConfig;
use app::{App, Effect};
use images::Images;
use ratatui::backend::Backend;
use ratatui::crossterm::event::{self, Event};
use ratatui::Terminal;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};
use worker::{Worker, WorkerEvent};

/// How long the loop waits for a key before it looks at the worker again.
const TICK: Duration = Duration::from_millis(25);

/// The log file in the workspace.
pub const LOG_FILE: &str = "folio.log";

/// Runs the console on `config` until the operator quits; the log goes to the workspace's
/// log file and the pane.
pub fn run(config: ConsoleConfig) -> Result<(), String> {
    use std::io::IsTerminal;
    if !(std::io::stdin().is_terminal() && std::io::stdout().is_terminal()) {
        return Err("the console needs a terminal on its input and output (ssh -t gives one over SSH)".into());
    }
    let workspace = config.session.workspace.clone();
    std::fs::create_dir_all(&workspace)
        .map_err(|e| format!("{}: cannot create the workspace: {e}", workspace.display()))?;
    let lines = log_sink::install(&workspace.join(LOG_FILE))?;
    let worker = Worker::start(config);
    let mut terminal = match ratatui::try_init() {
        Ok(terminal) => terminal,
        Err(error) => {
            ratatui::restore();
            return Err(format!("the terminal cannot be taken over: {error}"));
        }
    };
    // Terminals that answer no query (or answer late over SSH) get half-blocks.
    let picker = ratatui_image::picker::Picker::from_query_stdio()
        .unwrap_or_else(|_| ratatui_image::picker::Picker::halfblocks());
    let outcome = event_loop(
        &mut terminal,
        &worker,
        &lines,
        Images::new(picker),
        &mut TerminalKeys,
        &mut |_| {},
    );
    ratatui::restore();
    drop(worker);
    outcome
}

/// Where the event loop's terminal events come from.
pub trait EventSource {
    /// The next event, or `None` when none came within `timeout`.
    fn next(&mut self, timeout: Duration) -> Result<Option<Event>, String>;
}

/// The terminal's own events.
struct TerminalKeys;

impl EventSource for TerminalKeys {
    fn next(&mut self, timeout: Duration) -> Result<Option<Event>, String> {
        if event::poll(timeout).map_err(|e| format!("the terminal: {e}"))? {
            event::read().map(Some).map_err(|e| format!("the terminal: {e}"))
        } else {
            Ok(None)
        }
    }
}

/// The console's loop on `terminal` until the operator quits: events from `events`, the
/// worker's reports, the log's lines; `redrawn` gets the time from each key to the redraw
/// that shows it (the responsiveness benchmark listens there).
pub fn event_loop<B: Backend>(
    terminal: &mut Terminal<B>,
    worker: &Worker,
    lines: &Receiver<String>,
    mut images: Images,
    events: &mut dyn EventSource,
    redrawn: &mut dyn FnMut(Duration),
) -> Result<(), String> {
    let mut app = App::new();
    let mut fatal = None;
    let mut dirty = true;
    let mut last_key: Option<Instant> = None;
    loop {
        while let Ok(line) = lines.try_recv() {
            app.logged(line);
            dirty = true;
        }
        while let Ok(event) = worker.events.try_recv() {
            dirty = true;
            match event {
                WorkerEvent::Began(job) => app.began(job),
                WorkerEvent::Progress(progress) => app.progress(progress),
                WorkerEvent::Ended { .. } => app.ended(),
                WorkerEvent::View(view) => app.show(*view),
                WorkerEvent::Fatal(why) => {
                    tracing::error!("{why}");
                    fatal = Some(why);
                }
            }
        }
        if dirty {
            terminal
                .draw(|frame| panes::draw(frame, &app, &mut images))
                .map_err(|e| format!("the terminal: {e}"))?;
            if let Some(pressed) = last_key.take() {
                redrawn(pressed.elapsed());
            }
            dirty = false;
        }
        let Some(event) = events.next(TICK)? else {
            continue;
        };
        match event {
            Event::Key(key) => {
                last_key = Some(Instant::now());
                dirty = true;
                match app.on_key(key) {
                    Effect::None => {}
                    Effect::Run(command) => {
                        if fatal.is_none() {
                            worker.send(command);
                        }
                    }
                    Effect::Stop => {
                        tracing::warn!("STOP pressed");
                        worker.stop();
                    }
                    Effect::Quit => break,
                }
            }
            Event::Resize(..) => dirty = true,
            _ => {}
        }
    }
    match fatal {
        Some(why) => Err(why),
        None => Ok(()),
    }
}
