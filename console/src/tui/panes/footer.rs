//! The bottom line: the stop key, always first and always shown, then as many keys as fit.

use crate::tui::app::App;
use crate::tui::keys::{BINDINGS, STOP};
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::Frame;

/// Draws the footer into `area`.
pub fn draw(frame: &mut Frame, area: Rect, app: &App) {
    let stop = Style::new()
        .fg(Color::White)
        .bg(Color::Red)
        .add_modifier(Modifier::BOLD);
    let mut spans = vec![Span::styled(format!(" {} {} ", STOP.key, STOP.short), stop)];
    let mut used = spans[0].width();
    let wide = area.width >= 120;
    for binding in BINDINGS.iter().filter(|b| b.key != STOP.key && (wide || b.in_footer)) {
        let text = format!(" {} {}", binding.key, binding.short);
        if used + text.chars().count() > usize::from(area.width) {
            break;
        }
        used += text.chars().count();
        spans.push(Span::styled(text, Style::new().add_modifier(Modifier::BOLD)));
    }
    if app.busy() {
        let note = " · busy";
        if used + note.len() <= usize::from(area.width) {
            spans.push(Span::raw(note));
        }
    }
    frame.render_widget(Line::from(spans), area);
}
