//! The overlays: the help, listing every key, and the question asked before a command that
//! moves the robot or ends the session.

use crate::tui::keys::BINDINGS;
use crate::tui::panes::centred;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Clear, Paragraph, Wrap};
use ratatui::Frame;

/// Draws the help over `area`.
pub fn draw_help(frame: &mut Frame, area: Rect) {
    let width = area.width.saturating_sub(4).min(100);
    let rows = u16::try_from(BINDINGS.len()).unwrap_or(u16::MAX).saturating_add(2);
    let popup = centred(area, width, rows);
    let lines: Vec<Line> = BINDINGS
        .iter()
        .map(|b| {
            Line::from(vec![
                Span::styled(format!("{:>7}  ", b.key), Style::new().add_modifier(Modifier::BOLD)),
                Span::raw(b.long),
            ])
        })
        .collect();
    frame.render_widget(Clear, popup);
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(" Keys (? or Esc closes) ")),
        popup,
    );
}

/// Draws `question` over `area`.
pub fn draw_question(frame: &mut Frame, area: Rect, question: &str) {
    let popup = centred(area, area.width.saturating_sub(8).min(70), 5);
    frame.render_widget(Clear, popup);
    frame.render_widget(
        Paragraph::new(question.to_owned())
            .wrap(Wrap { trim: true })
            .block(Block::bordered().title(" Confirm ")),
        popup,
    );
}
