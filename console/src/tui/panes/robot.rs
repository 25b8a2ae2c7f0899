//! The robot pane: connection, what it does, the TCP pose, the air, and the motion limits.

use crate::session::view::Link;
use crate::tui::app::App;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph};
use ratatui::Frame;

/// Draws the robot pane into `area`.
pub fn draw(frame: &mut Frame, area: Rect, app: &App) {
    let Some(view) = &app.view else {
        frame.render_widget(Block::bordered().title(" Robot "), area);
        return;
    };
    let block = Block::bordered().title(format!(" Robot {} ", view.robot.address));
    let robot = &view.robot;
    let (link, colour) = link_words(&robot.link);
    let air = match robot.air {
        Some(true) => "air ON",
        Some(false) => "air off",
        None => "air ?",
    };
    let mut lines = vec![Line::styled(
        format!("{link} · {air} · {}", robot.activity),
        Style::new().fg(colour),
    )];
    if let Link::Down(why) = &robot.link {
        lines.push(Line::styled(why.clone(), Style::new().fg(Color::Red)));
    }
    lines.push(Line::raw(match robot.tcp {
        Some(p) => format!("TCP ({:.3}, {:.3}, {:.3}) m", p[0], p[1], p[2]),
        None => "TCP unknown".into(),
    }));
    lines.push(Line::raw(format!(
        "limits {:.2} m/s, {:.2} m/s²",
        robot.limits.0, robot.limits.1
    )));
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

/// A link in a word, and its colour.
pub fn link_words(link: &Link) -> (&'static str, Color) {
    match link {
        Link::Up => ("up", Color::Green),
        Link::Down(_) => ("DOWN", Color::Red),
        Link::Unknown => ("not tried", Color::Yellow),
    }
}
