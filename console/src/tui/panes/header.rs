//! The top line: the session, its template and mode, the counts, and the job under way.

use crate::session::store::SessionMode;
use crate::tui::app::App;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::Frame;

/// Draws the header into `area`.
pub fn draw(frame: &mut Frame, area: Rect, app: &App) {
    let mut spans = vec![Span::styled("Folio ", Style::new().add_modifier(Modifier::BOLD))];
    match &app.view {
        Some(view) => {
            let template = view
                .templates
                .get(view.active_template)
                .map(|t| file_name(t))
                .unwrap_or_else(|| "no template".into());
            let (placed, located, detected) = view.counts();
            let mode = match view.mode {
                SessionMode::Manual => "manual",
                SessionMode::Automatic => "automatic",
            };
            spans.push(Span::raw(format!(
                "session {} · {template} {}/{} · {mode} · {placed}/{located} placed · {detected} found",
                view.session.map_or("-".into(), |s| s.to_string()),
                view.active_template + 1,
                view.templates.len().max(1),
            )));
        }
        None => spans.push(Span::raw("opening the session…")),
    }
    let job = match &app.job {
        Some(job) if job.total > 0 => format!(" │ {} {}/{} {}", job.name, job.done, job.total, job.message),
        Some(job) => format!(" │ {} {}", job.name, job.message),
        None => " │ idle".into(),
    };
    // The job keeps its place; the session's line gives way on a narrow terminal.
    let job_width = u16::try_from(job.chars().count())
        .unwrap_or(u16::MAX)
        .min(area.width * 3 / 5);
    let [left, right] = Layout::horizontal([Constraint::Min(0), Constraint::Length(job_width)]).areas(area);
    frame.render_widget(Line::from(spans), left);
    frame.render_widget(Line::styled(job, Style::new().add_modifier(Modifier::BOLD)), right);
}

/// The last part of a path.
pub fn file_name(path: &str) -> String {
    std::path::Path::new(path)
        .file_name()
        .map_or_else(|| path.to_owned(), |n| n.to_string_lossy().into_owned())
}
