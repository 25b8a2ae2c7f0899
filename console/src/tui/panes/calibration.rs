//! The calibration pane: which parts the cell has, how old they are, and their residuals.

use crate::tui::app::App;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph};
use ratatui::Frame;

/// Draws the calibration pane into `area`.
pub fn draw(frame: &mut Frame, area: Rect, app: &App) {
    let block = Block::bordered().title(" Calibration ");
    let Some(view) = &app.view else {
        frame.render_widget(Paragraph::new("").block(block), area);
        return;
    };
    let calibration = &view.calibration;
    let mut lines = Vec::new();
    if calibration.parts.is_empty() {
        lines.push(Line::styled(
            "none: no robot motion (c calibrates)",
            Style::new().fg(Color::Red),
        ));
    } else {
        // Narrow panes name the parts by their first letters.
        let narrow = area.width < 50;
        let parts: Vec<String> = calibration
            .parts
            .iter()
            .map(|(name, there)| {
                let name = if narrow {
                    name.chars().take(4).collect()
                } else {
                    name.clone()
                };
                format!("{name} {}", if *there { "✓" } else { "✗" })
            })
            .collect();
        let age = calibration.age.as_deref().unwrap_or("age unknown");
        let colour = if calibration.valid { Color::Reset } else { Color::Red };
        lines.push(Line::styled(
            format!("{} · {age}", parts.join(" ")),
            Style::new().fg(colour),
        ));
        for (name, value) in &calibration.residuals {
            lines.push(Line::raw(format!("{name} {value}")));
        }
    }
    frame.render_widget(Paragraph::new(lines).block(block), area);
}
