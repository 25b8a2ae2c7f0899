//! Where the console's log goes while the UI owns the terminal: every event to the log file
//! in full, and a short line to the log pane over a channel; nothing to the terminal.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use tracing_subscriber::fmt::MakeWriter;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{fmt, EnvFilter, Layer};

/// What the console logs unless `RUST_LOG` says otherwise: the robot crate's routine lines
/// and the simulator's stay out.
const DEFAULT_FILTER: &str = "info,folio_robot=warn,folio_robot::sim=error";

/// Installs the console's logger, appending to `file`; the returned receiver gets the pane's
/// lines.
pub fn install(file: &Path) -> Result<Receiver<String>, String> {
    let opened = OpenOptions::new()
        .create(true)
        .append(true)
        .open(file)
        .map_err(|e| format!("{}: cannot open the log file: {e}", file.display()))?;
    let (sender, lines) = mpsc::channel();
    let filter = || EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER));
    let to_file = fmt::layer()
        .with_ansi(false)
        .with_writer(FileSink(Arc::new(Mutex::new(opened))))
        .with_filter(filter());
    let to_pane = fmt::layer()
        .with_ansi(false)
        .without_time()
        .with_target(false)
        .with_writer(PaneSink(Mutex::new(sender)))
        .with_filter(filter());
    tracing_subscriber::registry()
        .with(to_file)
        .with(to_pane)
        .try_init()
        .map_err(|e| format!("a logger is installed already: {e}"))?;
    Ok(lines)
}

/// The log file, shared by every event's writer.
struct FileSink(Arc<Mutex<File>>);

impl<'a> MakeWriter<'a> for FileSink {
    type Writer = FileLine;

    fn make_writer(&'a self) -> Self::Writer {
        FileLine(self.0.clone())
    }
}

/// One event's write to the log file.
struct FileLine(Arc<Mutex<File>>);

impl Write for FileLine {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).write(bytes)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).flush()
    }
}

/// The pane's channel.
struct PaneSink(Mutex<Sender<String>>);

impl<'a> MakeWriter<'a> for PaneSink {
    type Writer = PaneLine<'a>;

    fn make_writer(&'a self) -> Self::Writer {
        PaneLine {
            sink: self,
            text: Vec::new(),
        }
    }
}

/// One event's line for the pane, sent when the event is written whole.
struct PaneLine<'a> {
    sink: &'a PaneSink,
    text: Vec<u8>,
}

impl Write for PaneLine<'_> {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.text.extend_from_slice(bytes);
        Ok(bytes.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Drop for PaneLine<'_> {
    fn drop(&mut self) {
        let line = String::from_utf8_lossy(&self.text).trim_end().to_string();
        if !line.is_empty() {
            // A pane that is gone (the console quitting) has no use for the line.
            let _ = self.sink.0.lock().unwrap_or_else(|p| p.into_inner()).send(line);
        }
    }
}
