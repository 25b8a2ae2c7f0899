//! The console's screen: where each pane goes at any terminal size (80×24 at least), and the
//! overlays over them. Each pane draws one part of the [`App`] in a file of its own.

mod calibration;
mod footer;
mod fragment;
mod header;
mod help;
mod log;
mod projector;
mod robot;
mod session;
mod table;

use crate::tui::app::{App, Overlay};
use crate::tui::images::Images;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::Frame;

/// Rows the log pane takes (borders included) on a terminal of `height` rows.
fn log_rows(height: u16) -> u16 {
    (height / 5).clamp(5, 14)
}

/// Draws the whole console.
pub fn draw(frame: &mut Frame, app: &App, images: &mut Images) {
    let [top, body, log_area, bottom] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Min(8),
        Constraint::Length(log_rows(frame.area().height)),
        Constraint::Length(1),
    ])
    .areas(frame.area());
    header::draw(frame, top, app);
    let [left, right] = Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(body);
    let [session_area, table_area] =
        Layout::vertical([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(left);
    session::draw(frame, session_area, app);
    table::draw(frame, table_area, app, images);
    let tall = body.height >= 30;
    let [fragment_area, robot_area, projector_area, calibration_area] = Layout::vertical([
        Constraint::Min(5),
        Constraint::Length(if tall { 6 } else { 5 }),
        Constraint::Length(if tall { 4 } else { 3 }),
        Constraint::Length(if tall { 7 } else { 3 }),
    ])
    .areas(right);
    fragment::draw(frame, fragment_area, app, images);
    robot::draw(frame, robot_area, app);
    projector::draw(frame, projector_area, app);
    calibration::draw(frame, calibration_area, app);
    log::draw(frame, log_area, app);
    footer::draw(frame, bottom, app);
    match &app.overlay {
        Some(Overlay::Help) => help::draw_help(frame, frame.area()),
        Some(Overlay::Confirm { question, .. }) => help::draw_question(frame, body, question),
        None => {}
    }
}

/// A rectangle of `width` × `height` centred in `area` (clipped to it).
fn centred(area: Rect, width: u16, height: u16) -> Rect {
    let width = width.min(area.width);
    let height = height.min(area.height);
    Rect::new(
        area.x + (area.width - width) / 2,
        area.y + (area.height - height) / 2,
        width,
        height,
    )
}
