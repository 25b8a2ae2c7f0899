//! The table pane: the last camera frame with the fragments' boxes, numbers and targets, as
//! a terminal picture (half-blocks where the terminal shows no images).

use crate::tui::app::App;
use crate::tui::images::Images;
use ratatui::layout::Rect;
use ratatui::widgets::{Block, Paragraph};
use ratatui::Frame;

/// Draws the table pane into `area`.
pub fn draw(frame: &mut Frame, area: Rect, app: &App, images: &mut Images) {
    let block = Block::bordered().title(" Table ");
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let picture = app.view.as_ref().and_then(|v| v.table.as_ref());
    images.show_table(picture);
    if picture.is_some() {
        images.draw_table(frame, inner);
    } else {
        frame.render_widget(Paragraph::new("no frame yet (d detects)"), inner);
    }
}
