//! The pictures the panes show, kept as terminal-image states: built again only when the
//! picture changes, and drawn in whatever protocol the terminal speaks (kitty, sixel,
//! iTerm2), or in half-blocks, which every terminal and SSH session shows.

use crate::session::view::Picture;
use image::{DynamicImage, RgbImage};
use ratatui::layout::Rect;
use ratatui::Frame;
use ratatui_image::picker::Picker;
use ratatui_image::protocol::StatefulProtocol;
use ratatui_image::{Resize, StatefulImage};

/// One picture and its terminal state.
#[derive(Default)]
struct Slot {
    shown: Option<Picture>,
    state: Option<StatefulProtocol>,
}

impl Slot {
    fn update(&mut self, picker: &Picker, picture: Option<&Picture>) {
        if self.shown.as_ref() == picture {
            return;
        }
        self.shown = picture.cloned();
        self.state = picture
            .and_then(|p| RgbImage::from_raw(p.width, p.height, p.rgb.clone()))
            .map(|image| picker.new_resize_protocol(DynamicImage::ImageRgb8(image)));
    }

    fn draw(&mut self, frame: &mut Frame, area: Rect) {
        if let Some(state) = self.state.as_mut() {
            frame.render_stateful_widget(StatefulImage::default().resize(Resize::Scale(None)), area, state);
        }
    }
}

/// The table's, the selected fragment's and its target's pictures.
pub struct Images {
    picker: Picker,
    table: Slot,
    cutout: Slot,
    target: Slot,
}

impl Images {
    /// Pictures drawn with `picker`'s protocol.
    pub fn new(picker: Picker) -> Self {
        Self {
            picker,
            table: Slot::default(),
            cutout: Slot::default(),
            target: Slot::default(),
        }
    }

    /// Half-blocks only: what the tests and terminals that answer no query get.
    pub fn halfblocks() -> Self {
        Self::new(Picker::halfblocks())
    }

    /// The table picture to show.
    pub fn show_table(&mut self, picture: Option<&Picture>) {
        self.table.update(&self.picker, picture);
    }

    /// The selected fragment's pictures to show.
    pub fn show_fragment(&mut self, cutout: Option<&Picture>, target: Option<&Picture>) {
        self.cutout.update(&self.picker, cutout);
        self.target.update(&self.picker, target);
    }

    /// Draws the table picture into `area`.
    pub fn draw_table(&mut self, frame: &mut Frame, area: Rect) {
        self.table.draw(frame, area);
    }

    /// Draws the fragment's cut-out into `area`.
    pub fn draw_cutout(&mut self, frame: &mut Frame, area: Rect) {
        self.cutout.draw(frame, area);
    }

    /// Draws the fragment's target region into `area`.
    pub fn draw_target(&mut self, frame: &mut Frame, area: Rect) {
        self.target.draw(frame, area);
    }
}
