//! The log pane: the newest lines (or older ones, scrolled back with Tab).

use crate::tui::app::App;
use ratatui::layout::Rect;
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph};
use ratatui::Frame;

/// Draws the log pane into `area`.
pub fn draw(frame: &mut Frame, area: Rect, app: &App) {
    let title = if app.log_back > 0 {
        format!(" Log ({} back; Shift-Tab forward) ", app.log_back)
    } else {
        " Log ".into()
    };
    let block = Block::bordered().title(title);
    let rows = usize::from(block.inner(area).height);
    let end = app.log.len().saturating_sub(app.log_back);
    let start = end.saturating_sub(rows);
    let lines: Vec<Line> = app.log.range(start..end).map(|line| Line::raw(line.clone())).collect();
    frame.render_widget(Paragraph::new(lines).block(block), area);
}
