//! The session pane: every fragment of the last detection, its state and its placement,
//! with the selection kept in view.

use crate::session::view::{FragmentStatus, FragmentView, Link};
use crate::tui::app::App;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph};
use ratatui::Frame;

/// Draws the session pane into `area`.
pub fn draw(frame: &mut Frame, area: Rect, app: &App) {
    let camera = app.view.as_ref().map_or_else(String::new, |v| match &v.camera.link {
        Link::Down(_) => format!(" camera DOWN · {} ", v.camera.source),
        _ => format!(" camera · {} ", v.camera.source),
    });
    let block = Block::bordered().title(" Fragments ").title_bottom(camera);
    let inner = block.inner(area);
    let lines: Vec<Line> = match &app.view {
        Some(view) if !view.fragments.is_empty() => view
            .fragments
            .iter()
            .enumerate()
            .map(|(position, fragment)| row(fragment, position == app.selected))
            .collect(),
        Some(_) => vec![Line::raw("no fragments yet: lay them in the detection area, press d")],
        None => vec![Line::raw("opening…")],
    };
    let rows = usize::from(inner.height.max(1));
    let first = app.selected.saturating_sub(rows.saturating_sub(1));
    let shown: Vec<Line> = lines.into_iter().skip(first).take(rows).collect();
    frame.render_widget(Paragraph::new(shown).block(block), area);
}

fn row(fragment: &FragmentView, selected: bool) -> Line<'static> {
    let detail = match (fragment.status, &fragment.error) {
        (FragmentStatus::Placed, Some(error)) => format!(
            "{} {:.1} mm {:.1}°",
            fragment.placed_by.as_deref().unwrap_or(""),
            error.distance_mm,
            error.angle_deg
        ),
        (FragmentStatus::Placed, None) => format!("{} (not measured)", fragment.placed_by.as_deref().unwrap_or("")),
        (FragmentStatus::Located, _) => fragment
            .verification
            .map_or_else(String::new, |v| format!("score {v:.2}")),
        _ => String::new(),
    };
    let text = format!(
        "{} {:>3} {:<11} {detail}",
        if selected { '>' } else { ' ' },
        fragment.index,
        fragment.status.word()
    );
    let colour = match fragment.status {
        FragmentStatus::Placed => Color::Green,
        FragmentStatus::Interrupted => Color::Red,
        FragmentStatus::NotLocated | FragmentStatus::Skipped => Color::DarkGray,
        FragmentStatus::Located => Color::Reset,
    };
    let mut style = Style::new().fg(colour);
    if selected {
        style = style.add_modifier(Modifier::REVERSED);
    }
    Line::styled(text, style)
}
