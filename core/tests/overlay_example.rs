//! The guidance scene the repository ships (`projector/examples/guidance.json`, the scene file
//! `folio-projector --headless --scene` reads) is a valid scene of the overlay protocol, and everything in it lands on the 1920×1080 projector.

use folio_core::overlay::{Frame, Scene, Shape};

#[test]
fn the_shipped_guidance_scene_is_valid_and_on_screen() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../projector/examples/guidance.json");
    let text = std::fs::read_to_string(path).unwrap();
    let scene: Scene = serde_json::from_str(&text).unwrap();
    scene.validate().unwrap();
    assert!(
        scene.items.iter().any(|i| i.frame == Frame::Camera),
        "camera-frame boxes are mapped"
    );
    assert!(scene.items.iter().any(|i| matches!(i.shape, Shape::Image { .. })));
    for item in &scene.items {
        for p in item.projector_points(&scene) {
            assert!(
                (0.0..=1920.0).contains(&p.x) && (0.0..=1080.0).contains(&p.y),
                "{} at {p}",
                item.id
            );
        }
    }
}
