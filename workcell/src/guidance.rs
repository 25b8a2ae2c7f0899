//! The guidance the projector draws, as in the study: a box and its number around every
//! fragment still waiting in the detection area, and for the selected fragment its outline
//! at its target in the reconstruction area with an arrow along the template's x axis (the
//! way the page's lines run). Everything is computed in projector pixels from the
//! calibration.

use crate::cell_map::CellMap;
use crate::WorkcellError;
use folio_core::overlay::{Emphasis, Frame, Item, Scene, Shape, Style};
use folio_core::reconstruction::ReconstructionArea;
use folio_core::{FragmentRecord, Similarity2};
use nalgebra::{Point2, Vector2};

/// Every how many outline points one is drawn (the outline is pixel-dense).
const OUTLINE_STEP: usize = 4;

/// Length of the orientation arrow on the table, metres.
const ARROW_M: f64 = 0.03;

const WAITING: [u8; 4] = [120, 220, 255, 255];
const SELECTED: [u8; 4] = [255, 230, 60, 255];

/// What one guidance scene shows.
pub struct Guided<'a> {
    /// The fragment to place now.
    pub selected: &'a FragmentRecord,
    /// Its pose, frame pixels to template pixels.
    pub template_t_frame: &'a Similarity2,
    /// The fragments still waiting.
    pub others: Vec<&'a FragmentRecord>,
}

/// The scene for `guided`.
pub fn guidance_scene(map: &CellMap, area: &ReconstructionArea, guided: &Guided) -> Result<Scene, WorkcellError> {
    let mut items = Vec::new();
    for (record, colour) in
        std::iter::once((guided.selected, SELECTED)).chain(guided.others.iter().map(|r| (*r, WAITING)))
    {
        let [x, y, w, h] = record.bbox.map(f64::from);
        let corners =
            [(x, y), (x + w, y), (x + w, y + h), (x, y + h)].map(|(u, v)| map.projector_of_pixel(Point2::new(u, v)));
        let points = corners.into_iter().collect::<Result<Vec<_>, _>>()?;
        let label_at = points[0];
        items.push(item(
            format!("box-{}", record.index),
            Shape::Polygon { points, closed: true },
            colour,
        ));
        items.push(item(
            format!("index-{}", record.index),
            Shape::Text {
                at: [label_at[0], label_at[1] - 30.0],
                text: record.index.to_string(),
                size_px: 24.0,
            },
            colour,
        ));
    }
    let on_table = |pixel: Point2<f64>| area.table_t_template.apply(guided.template_t_frame.apply(pixel));
    let outline = guided
        .selected
        .outline
        .outer
        .iter()
        .step_by(OUTLINE_STEP)
        .map(|&[x, y]| map.projector_of_table(on_table(Point2::new(f64::from(x), f64::from(y)))))
        .collect::<Result<Vec<_>, _>>()?;
    items.push(item(
        "target-outline".into(),
        Shape::Polygon {
            points: outline,
            closed: true,
        },
        SELECTED,
    ));
    let centre = on_table(guided.selected.centroid_point());
    let yaw = area.table_t_template.angle_rad();
    let tip = centre + Vector2::new(yaw.cos(), yaw.sin()) * ARROW_M;
    items.push(item(
        "target-orientation".into(),
        Shape::Arrow {
            from: map.projector_of_table(centre)?,
            to: map.projector_of_table(tip)?,
        },
        SELECTED,
    ));
    let scene = Scene {
        items,
        ..Scene::default()
    };
    scene
        .validate()
        .map_err(|e| WorkcellError::Projector(format!("the guidance scene: {e}")))?;
    Ok(scene)
}

fn item(id: String, shape: Shape, color: [u8; 4]) -> Item {
    Item {
        id,
        shape,
        frame: Frame::Projector,
        style: Style {
            color,
            line_width_px: 3.0,
            fill: None,
        },
        emphasis: Emphasis::Normal,
    }
}
