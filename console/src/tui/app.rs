//! The console's state on the UI thread and what each key does to it. A key becomes an
//! [`Effect`] (a command for the worker, a stop, a quit) or changes only what is shown; the
//! worker's events update the view, the job line and the log. Nothing here blocks or draws.

use crate::session::engine::Command;
use crate::session::store::SessionMode;
use crate::session::view::{FragmentStatus, SessionView};
use folio_core::job::ProgressEvent;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Log lines kept for the pane (the log file keeps them all).
const LOG_KEPT: usize = 500;

/// Digits typed within this long of each other make one fragment number.
const DIGIT_GAP: Duration = Duration::from_millis(1200);

/// What a key asks of the outside.
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    /// Nothing beyond a redraw.
    None,
    /// Run a command on the worker.
    Run(Command),
    /// Stop the robot and cancel the job under way.
    Stop,
    /// Leave the console.
    Quit,
}

/// What covers the panes, if anything.
#[derive(Debug, Clone, PartialEq)]
pub enum Overlay {
    /// The key help.
    Help,
    /// A question before a command that moves the robot or ends the session.
    Confirm {
        /// The question.
        question: String,
        /// What a yes runs.
        then: Effect,
    },
}

/// The job under way, as the header shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct JobLine {
    /// Its name.
    pub name: String,
    /// Steps done and in all.
    pub done: u64,
    /// Steps in all (0 while unknown).
    pub total: u64,
    /// The last thing it said.
    pub message: String,
}

/// The console's state.
pub struct App {
    /// What the worker last showed of the session; `None` until it opened.
    pub view: Option<SessionView>,
    /// The selected fragment's position in the view's list.
    pub selected: usize,
    /// What covers the panes.
    pub overlay: Option<Overlay>,
    /// The job under way.
    pub job: Option<JobLine>,
    /// Log lines, oldest first.
    pub log: VecDeque<String>,
    /// How far the log is scrolled back, lines.
    pub log_back: usize,
    /// Digits typed so far, and when the last came.
    typed: Option<(String, Instant)>,
    /// Set once the operator quits.
    pub quitting: bool,
}

impl Default for App {
    fn default() -> Self {
        Self::new()
    }
}

impl App {
    /// An empty console, waiting for the worker's first view.
    pub fn new() -> Self {
        Self {
            view: None,
            selected: 0,
            overlay: None,
            job: None,
            log: VecDeque::new(),
            log_back: 0,
            typed: None,
            quitting: false,
        }
    }

    /// Adds a line that reached the log to the log pane.
    pub fn logged(&mut self, line: impl Into<String>) {
        self.log.push_back(line.into());
        while self.log.len() > LOG_KEPT {
            self.log.pop_front();
        }
    }

    /// Says something to the operator: through the log (file and pane) where a logger is
    /// installed, straight to the pane where none is (the tests).
    fn say(&mut self, line: impl Into<String>) {
        let line = line.into();
        if tracing::dispatcher::has_been_set() {
            tracing::info!("{line}");
        } else {
            self.logged(line);
        }
    }

    /// Takes the worker's new view, keeping the selection on the same fragment.
    pub fn show(&mut self, view: SessionView) {
        let index = self.selected_index();
        self.selected = index
            .and_then(|k| view.fragments.iter().position(|f| f.index == k))
            .unwrap_or(0)
            .min(view.fragments.len().saturating_sub(1));
        self.view = Some(view);
    }

    /// A job's progress.
    pub fn progress(&mut self, event: ProgressEvent) {
        self.job = Some(JobLine {
            name: event.job,
            done: event.done,
            total: event.total,
            message: event.message,
        });
    }

    /// A job began.
    pub fn began(&mut self, name: String) {
        self.job = Some(JobLine {
            name,
            done: 0,
            total: 0,
            message: String::new(),
        });
    }

    /// A job ended (the worker logged what it said).
    pub fn ended(&mut self) {
        self.job = None;
    }

    /// The selected fragment's index, if any.
    pub fn selected_index(&self) -> Option<usize> {
        self.view.as_ref()?.fragments.get(self.selected).map(|f| f.index)
    }

    /// Whether a job runs.
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// What `key` does.
    pub fn on_key(&mut self, key: KeyEvent) -> Effect {
        if key.kind == KeyEventKind::Release {
            return Effect::None;
        }
        // The stop key works whatever covers the panes.
        if key.code == KeyCode::Char(' ') {
            self.overlay = None;
            return Effect::Stop;
        }
        if key.code == KeyCode::Char('c') && key.modifiers.contains(KeyModifiers::CONTROL) {
            return self.ask_quit();
        }
        match self.overlay.take() {
            Some(Overlay::Help) => {
                if !matches!(key.code, KeyCode::Char('?') | KeyCode::Esc | KeyCode::Char('q')) {
                    self.overlay = Some(Overlay::Help);
                }
                return Effect::None;
            }
            Some(Overlay::Confirm { then, .. }) => {
                return match key.code {
                    KeyCode::Char('y') | KeyCode::Char('Y') => {
                        if then == Effect::Quit {
                            self.quitting = true;
                        }
                        then
                    }
                    _ => {
                        self.say("not done");
                        Effect::None
                    }
                };
            }
            None => {}
        }
        match key.code {
            KeyCode::Char('?') => {
                self.overlay = Some(Overlay::Help);
                Effect::None
            }
            KeyCode::Char('q') => self.ask_quit(),
            KeyCode::Up | KeyCode::Char('k') => {
                self.selected = self.selected.saturating_sub(1);
                Effect::None
            }
            KeyCode::Down | KeyCode::Char('j') => {
                let last = self.view.as_ref().map_or(0, |v| v.fragments.len().saturating_sub(1));
                self.selected = (self.selected + 1).min(last);
                Effect::None
            }
            KeyCode::Char(digit @ '0'..='9') => {
                self.type_digit(digit);
                Effect::None
            }
            KeyCode::Tab => {
                self.log_back = (self.log_back + 1).min(self.log.len().saturating_sub(1));
                Effect::None
            }
            KeyCode::BackTab => {
                self.log_back = self.log_back.saturating_sub(1);
                Effect::None
            }
            KeyCode::Enter => self.on_selected(Command::Guide),
            KeyCode::Char('r') => self.on_selected(Command::RobotPlace),
            KeyCode::Char('h') => self.on_selected(Command::HandPlaced),
            KeyCode::Char('u') => self.on_selected(Command::Undo),
            KeyCode::Char('s') => self.on_selected(Command::Skip),
            KeyCode::Char('d') => self.run(Command::Detect),
            KeyCode::Char('t') => self.run(Command::NextTemplate),
            KeyCode::Char('e') => self.run(Command::Export),
            KeyCode::Char('b') => self.run(Command::Bench),
            KeyCode::Char('l') => self.run(Command::Reconnect),
            KeyCode::Char('m') => {
                let next = match self.view.as_ref().map(|v| v.mode) {
                    Some(SessionMode::Manual) => SessionMode::Automatic,
                    _ => SessionMode::Manual,
                };
                self.run(Command::SetMode(next))
            }
            KeyCode::Char('a') if self.view.as_ref().is_some_and(|v| v.mode == SessionMode::Manual) => {
                self.say("automatic placement is for automatic mode: m switches to it");
                Effect::None
            }
            KeyCode::Char('a') => self.confirm(
                "The robot places every located fragment in turn. Start? (y/n)",
                Command::PlaceAll,
            ),
            KeyCode::Char('c') => self.confirm(
                "Calibration moves the robot through 20 views with the target on the tool. Start? (y/n)",
                Command::Calibrate,
            ),
            KeyCode::Char('n') => self.confirm("Finish this session and start a new one? (y/n)", Command::NewSession),
            KeyCode::Esc => Effect::None,
            _ => Effect::None,
        }
    }

    fn ask_quit(&mut self) -> Effect {
        if self.busy() {
            self.overlay = Some(Overlay::Confirm {
                question: "A job runs; quitting stops it (the session is kept). Quit? (y/n)".into(),
                then: Effect::Quit,
            });
            Effect::None
        } else {
            self.quitting = true;
            Effect::Quit
        }
    }

    fn type_digit(&mut self, digit: char) {
        let now = Instant::now();
        let mut number = match self.typed.take() {
            Some((typed, at)) if now.duration_since(at) < DIGIT_GAP => typed,
            _ => String::new(),
        };
        number.push(digit);
        let Some(view) = &self.view else {
            return;
        };
        let position_of = |typed: &str| {
            let wanted: usize = typed.parse().ok()?;
            view.fragments.iter().position(|f| f.index == wanted)
        };
        // A number no fragment has starts again at this digit.
        let found = position_of(&number).or_else(|| {
            number = digit.to_string();
            position_of(&number)
        });
        match found {
            Some(position) => self.selected = position,
            None => self.say(format!("there is no fragment {number}")),
        }
        self.typed = Some((number, now));
    }

    /// A command on the selected fragment.
    fn on_selected(&mut self, command: fn(usize) -> Command) -> Effect {
        match self.selected_index() {
            Some(k) => {
                let status = self
                    .view
                    .as_ref()
                    .and_then(|v| v.fragments.get(self.selected))
                    .map(|f| f.status);
                if status == Some(FragmentStatus::NotLocated) {
                    self.say(format!("fragment {k} is not located: nothing to guide or place"));
                    return Effect::None;
                }
                self.run(command(k))
            }
            None => {
                self.say("no fragment is selected: detect first (d)");
                Effect::None
            }
        }
    }

    fn run(&mut self, command: Command) -> Effect {
        if let Some(job) = &self.job {
            let said = format!("busy with {}: wait, or Space stops it", job.name);
            self.say(said);
            return Effect::None;
        }
        Effect::Run(command)
    }

    fn confirm(&mut self, question: &str, command: Command) -> Effect {
        if let Effect::Run(command) = self.run(command) {
            self.overlay = Some(Overlay::Confirm {
                question: question.into(),
                then: Effect::Run(command),
            });
        }
        Effect::None
    }
}
