//! The selected fragment: its pose, target, score and placement, with its cut-out and the
//! template region it belongs to side by side when the pane has room.

use crate::session::view::FragmentView;
use crate::tui::app::App;
use crate::tui::images::Images;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph};
use ratatui::Frame;

/// Lines of text above the pictures.
const TEXT_ROWS: u16 = 5;

/// Draws the fragment pane into `area`.
pub fn draw(frame: &mut Frame, area: Rect, app: &App, images: &mut Images) {
    let fragment = app.view.as_ref().and_then(|v| v.fragments.get(app.selected));
    let title = fragment.map_or(" Fragment ".into(), |f| format!(" Fragment {} ", f.index));
    let block = Block::bordered().title(title);
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let Some(fragment) = fragment else {
        frame.render_widget(Paragraph::new("none selected"), inner);
        images.show_fragment(None, None);
        return;
    };
    let [text_area, pictures] =
        Layout::vertical([Constraint::Length(TEXT_ROWS.min(inner.height)), Constraint::Min(0)]).areas(inner);
    frame.render_widget(Paragraph::new(lines(fragment)), text_area);
    images.show_fragment(fragment.cutout.as_ref(), fragment.target_region.as_ref());
    if pictures.height >= 3 {
        let [left, right] =
            Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(pictures);
        images.draw_cutout(frame, left);
        images.draw_target(frame, right);
    }
}

fn lines(fragment: &FragmentView) -> Vec<Line<'static>> {
    let mut lines = vec![Line::raw(format!(
        "{} · {} px² · {}",
        fragment.status.word(),
        fragment.area_px,
        if fragment.method.is_empty() {
            "-"
        } else {
            &fragment.method
        }
    ))];
    lines.push(Line::raw(match (fragment.pose, fragment.verification) {
        (Some((rotation, scale)), Some(score)) => format!("pose {rotation:.1}° ×{scale:.3} · score {score:.2}"),
        (Some((rotation, scale)), None) => format!("pose {rotation:.1}° ×{scale:.3}"),
        _ => "not located".into(),
    }));
    lines.push(Line::raw(match fragment.target {
        Some((centre, turn)) => format!("target ({:.1}, {:.1}) mm, turn {turn:.1}°", centre[0], centre[1]),
        None => "target: calibrate and locate first".into(),
    }));
    lines.push(Line::raw(match (&fragment.error, &fragment.placed_by) {
        (Some(error), by) => format!(
            "placed{}: {:.2} mm, {:.2}° off",
            by.as_ref().map_or(String::new(), |b| format!(" by {b}")),
            error.distance_mm,
            error.angle_deg
        ),
        (None, Some(by)) => format!("placed by {by}, not measured"),
        (None, None) => "not placed".into(),
    }));
    if let Some(note) = &fragment.note {
        lines.push(Line::raw(format!("note: {note}")));
    }
    lines
}
