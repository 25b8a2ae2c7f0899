//! The console's worker thread: it owns the session engine, runs one command at a time with
//! a fresh cancel token and a progress channel, tries lost devices again while idle, and
//! reports to the UI thread as [`WorkerEvent`]s; what it says goes to the log. The stop reaches the robot from
//! the UI thread through the engine's stop slot, without waiting for the worker.

use crate::config::ConsoleConfig;
use crate::session::engine::{Command, Engine, StopSlot};
use crate::session::view::SessionView;
use folio_core::job::{CancelToken, Progress, ProgressEvent};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often an idle worker tries the devices that are down.
const RECONNECT_EVERY: Duration = Duration::from_secs(2);

/// What the worker tells the UI.
#[derive(Debug)]
pub enum WorkerEvent {
    /// A job began.
    Began(String),
    /// A job's progress.
    Progress(ProgressEvent),
    /// A job ended.
    Ended {
        /// Its name.
        job: String,
        /// What it said, or why it failed.
        outcome: Result<String, String>,
    },
    /// The session as it now stands.
    View(Box<SessionView>),
    /// The session could not be opened; the console can only say why and quit.
    Fatal(String),
}

/// The UI thread's side of the worker.
pub struct Worker {
    commands: Option<Sender<Command>>,
    /// Where the worker's events arrive.
    pub events: Receiver<WorkerEvent>,
    cancel: Arc<Mutex<CancelToken>>,
    stop: StopSlot,
    busy: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    /// Starts the worker on `config`; it opens the session and reports back.
    pub fn start(config: ConsoleConfig) -> Self {
        let (commands, inbox) = mpsc::channel();
        let (events_out, events) = mpsc::channel();
        let cancel = Arc::new(Mutex::new(CancelToken::new()));
        let stop: StopSlot = Arc::new(Mutex::new(None));
        let busy = Arc::new(AtomicBool::new(false));
        let shared = Shared {
            cancel: cancel.clone(),
            stop: stop.clone(),
            busy: busy.clone(),
        };
        let thread = std::thread::Builder::new()
            .name("folio worker".into())
            .spawn(move || work(config, inbox, events_out, shared))
            .ok();
        Self {
            commands: Some(commands),
            events,
            cancel,
            stop,
            busy,
            thread,
        }
    }

    /// Hands a command to the worker.
    pub fn send(&self, command: Command) {
        if let Some(commands) = &self.commands {
            // A worker that is gone has said why already (Fatal, or its thread's end).
            let _ = commands.send(command);
        }
    }

    /// Whether a command runs.
    pub fn busy(&self) -> bool {
        self.busy.load(Ordering::SeqCst)
    }

    /// Cancels the job under way and stops the robot now: the dashboard's stop is sent on a
    /// thread of its own, so the UI never waits for the network.
    pub fn stop(&self) {
        self.cancel.lock().unwrap_or_else(|p| p.into_inner()).cancel();
        let handle = self.stop.lock().unwrap_or_else(|p| p.into_inner()).clone();
        if let Some(handle) = handle {
            let _ = std::thread::Builder::new().name("folio stop".into()).spawn(move || {
                if let Err(error) = handle.stop() {
                    tracing::error!("the robot's stop was not delivered: {error}");
                }
            });
        }
    }
}

impl Drop for Worker {
    /// Stops what runs and waits for the worker to end, so that the store is closed cleanly.
    fn drop(&mut self) {
        if self.busy() {
            self.stop();
        }
        self.commands = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// What the worker shares with the UI thread.
struct Shared {
    cancel: Arc<Mutex<CancelToken>>,
    stop: StopSlot,
    busy: Arc<AtomicBool>,
}

fn work(config: ConsoleConfig, inbox: Receiver<Command>, events: Sender<WorkerEvent>, shared: Shared) {
    let (mut engine, reported) = match Engine::open(config, shared.stop.clone()) {
        Ok(opened) => opened,
        Err(why) => {
            let _ = events.send(WorkerEvent::Fatal(why));
            return;
        }
    };
    tracing::info!("session {} open", engine.session());
    for line in reported {
        tracing::warn!("{line}");
    }
    for line in engine.reconnect() {
        tracing::info!("{line}");
    }
    send_view(&engine, &events);
    loop {
        match inbox.recv_timeout(RECONNECT_EVERY) {
            Ok(command) => {
                let job = command.job();
                let cancel = CancelToken::new();
                *shared.cancel.lock().unwrap_or_else(|p| p.into_inner()) = cancel.clone();
                shared.busy.store(true, Ordering::SeqCst);
                let _ = events.send(WorkerEvent::Began(job.clone()));
                let (progress, updates) = Progress::channel(&job);
                let forward = events.clone();
                let forwarder = std::thread::spawn(move || {
                    for update in updates {
                        let _ = forward.send(WorkerEvent::Progress(update));
                    }
                });
                let outcome = engine.run(&command, &progress, &cancel);
                drop(progress);
                let _ = forwarder.join();
                match &outcome {
                    Ok(said) => tracing::info!("{job}: {said}"),
                    Err(why) => tracing::warn!("{job} failed: {why}"),
                }
                send_view(&engine, &events);
                shared.busy.store(false, Ordering::SeqCst);
                let _ = events.send(WorkerEvent::Ended { job, outcome });
            }
            Err(RecvTimeoutError::Timeout) => {
                let said = engine.reconnect();
                if !said.is_empty() {
                    for line in said {
                        tracing::info!("{line}");
                    }
                    send_view(&engine, &events);
                }
            }
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
}

fn send_view(engine: &Engine, events: &Sender<WorkerEvent>) {
    match engine.view() {
        Ok(view) => {
            let _ = events.send(WorkerEvent::View(Box::new(view)));
        }
        Err(why) => tracing::error!("the session cannot be shown: {why}"),
    }
}
