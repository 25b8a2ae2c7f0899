//! What the projector shows: the idle screen, and how a console's message changes the scene
//! (the window and the headless server both follow these rules).

use folio_core::overlay::{Frame, Item, Message, OverlayError, Scene, Shape, Style};

/// What the projector shows with no console: a dim line of text at the table's corner.
pub fn idle_scene() -> Scene {
    Scene {
        items: vec![Item {
            id: "idle".into(),
            shape: Shape::Text {
                at: [40.0, 40.0],
                text: "Folio projector: waiting for the console".into(),
                size_px: 28.0,
            },
            frame: Frame::Projector,
            style: Style {
                color: [90, 90, 90, 255],
                ..Style::default()
            },
            emphasis: Default::default(),
        }],
        ..Scene::default()
    }
}

/// Applies a checked message to `scene`; a refused update leaves it as it was.
pub fn apply_message(scene: &mut Scene, message: Message) -> Result<(), OverlayError> {
    match message {
        Message::Scene(new) => {
            *scene = new;
            Ok(())
        }
        Message::Update(update) => scene.apply(update),
        Message::Idle => {
            *scene = idle_scene();
            Ok(())
        }
        Message::Hello { .. } => Ok(()),
    }
}
