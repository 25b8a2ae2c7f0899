//! The projector pane: connection and what it shows.

use crate::session::view::Link;
use crate::tui::app::App;
use crate::tui::panes::robot::link_words;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph};
use ratatui::Frame;

/// Draws the projector pane into `area`.
pub fn draw(frame: &mut Frame, area: Rect, app: &App) {
    let block = Block::bordered().title(" Projector ");
    let Some(view) = &app.view else {
        frame.render_widget(Paragraph::new("").block(block), area);
        return;
    };
    let projector = &view.projector;
    let (link, colour) = link_words(&projector.link);
    let mut lines = vec![Line::styled(
        format!("{link} · shows {}", projector.scene),
        Style::new().fg(colour),
    )];
    if let Link::Down(why) = &projector.link {
        lines.push(Line::styled(why.clone(), Style::new().fg(Color::Red)));
    }
    lines.push(Line::raw(projector.socket.clone()));
    frame.render_widget(Paragraph::new(lines).block(block), area);
}
