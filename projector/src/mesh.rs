//! A scene turned into what the GPU draws: coloured triangles (lyon's fill and stroke
//! tessellation of every outline, box, arrow and chessboard), image quads and text runs, all in
//! projector pixels (camera-frame items mapped through the scene's homography).

use base64::Engine;
use folio_core::overlay::{rect_corners, Emphasis, Item, Rgba, Scene, Shape, Style};
use lyon::math::point;
use lyon::path::Path;
use lyon::tessellation::{
    BuffersBuilder, FillOptions, FillTessellator, FillVertex, LineJoin, StrokeOptions, StrokeTessellator, StrokeVertex,
    VertexBuffers,
};

/// Curves are flattened to within this many pixels.
const TOLERANCE_PX: f32 = 0.05;

/// A highlighted item's lines are this much wider.
const HIGHLIGHT_WIDTH_FACTOR: f64 = 1.5;

/// Height of a box's label, pixels; it sits just above the box's first corner.
pub const LABEL_SIZE_PX: f64 = 28.0;

/// One vertex of the coloured-triangle pipeline.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Projector pixels (centre of the top-left pixel at (0, 0)).
    pub position: [f32; 2],
    /// Straight (not premultiplied) RGBA, 0 to 1.
    pub color: [f32; 4],
}

/// A decoded image and the projector-pixel corners it is stretched over (top-left, top-right,
/// bottom-right, bottom-left).
#[derive(Debug, Clone, PartialEq)]
pub struct ImageQuad {
    /// Corners, projector pixels.
    pub corners: [[f32; 2]; 4],
    /// Width and height of the image, pixels.
    pub size: (u32, u32),
    /// RGBA8 pixels, row by row.
    pub rgba: Vec<u8>,
}

/// Text to draw with its top-left corner at `at`.
#[derive(Debug, Clone, PartialEq)]
pub struct TextRun {
    /// Top-left corner, projector pixels.
    pub at: [f32; 2],
    /// The text.
    pub text: String,
    /// Glyph height, pixels.
    pub size_px: f32,
    /// Colour.
    pub color: Rgba,
}

/// One step of the draw order.
#[derive(Debug, Clone, PartialEq)]
pub enum DrawStep {
    /// Indices `start..end` of the triangle mesh.
    Triangles(std::ops::Range<u32>),
    /// The image with this index in [`SceneMesh::images`].
    Image(usize),
}

/// Everything a frame draws: triangles and images in item order, then the text on top (labels
/// must stay readable over whatever they annotate).
#[derive(Debug, Default)]
pub struct SceneMesh {
    /// Triangle vertices.
    pub vertices: Vec<Vertex>,
    /// Triangle indices.
    pub indices: Vec<u32>,
    /// Decoded images.
    pub images: Vec<ImageQuad>,
    /// Text runs, drawn last.
    pub texts: Vec<TextRun>,
    /// The draw order of triangles and images.
    pub steps: Vec<DrawStep>,
}

/// Why a scene cannot be drawn.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// An image item's data is not a PNG.
    #[error("item '{id}': the image is not a readable PNG: {reason}")]
    Image {
        /// The item.
        id: String,
        /// What is wrong.
        reason: String,
    },
    /// Tessellation failed (degenerate geometry).
    #[error("item '{id}': cannot tessellate: {reason}")]
    Tessellation {
        /// The item.
        id: String,
        /// What is wrong.
        reason: String,
    },
}

impl SceneMesh {
    /// Builds the mesh of a (validated) scene; blinking items are drawn when `blink_on`.
    pub fn build(scene: &Scene, blink_on: bool) -> Result<Self, MeshError> {
        let mut mesh = Self::default();
        for item in &scene.items {
            if item.emphasis == Emphasis::Blink && !blink_on {
                continue;
            }
            let first_index = mesh.indices.len() as u32;
            mesh.add_item(scene, item)?;
            let last_index = mesh.indices.len() as u32;
            if last_index > first_index {
                mesh.steps.push(DrawStep::Triangles(first_index..last_index));
            }
        }
        Ok(mesh)
    }

    fn add_item(&mut self, scene: &Scene, item: &Item) -> Result<(), MeshError> {
        let style = emphasised(&item.style, item.emphasis);
        let map = |p: [f64; 2]| {
            let [x, y] = scene.to_projector(item.frame, p);
            [x as f32, y as f32]
        };
        let tessellation = |reason: String| MeshError::Tessellation {
            id: item.id.clone(),
            reason,
        };
        match &item.shape {
            Shape::Polygon { points, closed } => {
                let mapped: Vec<[f32; 2]> = points.iter().map(|&p| map(p)).collect();
                self.outline(&mapped, *closed, &style).map_err(tessellation)?;
            }
            Shape::Box { rect, label } => {
                let corners = rect_corners(rect).map(map);
                self.outline(&corners, true, &style).map_err(tessellation)?;
                if let Some(label) = label {
                    let [x, y] = corners[0];
                    self.texts.push(TextRun {
                        at: [x, y - LABEL_SIZE_PX as f32 - 4.0],
                        text: label.clone(),
                        size_px: LABEL_SIZE_PX as f32,
                        color: style.color,
                    });
                }
            }
            Shape::Text { at, text, size_px } => self.texts.push(TextRun {
                at: map(*at),
                text: text.clone(),
                size_px: *size_px as f32,
                color: style.color,
            }),
            Shape::Arrow { from, to } => self.arrow(map(*from), map(*to), &style).map_err(tessellation)?,
            Shape::Image { rect, png_base64 } => {
                let (size, rgba) = decode_png(png_base64).map_err(|reason| MeshError::Image {
                    id: item.id.clone(),
                    reason,
                })?;
                self.images.push(ImageQuad {
                    corners: rect_corners(rect).map(map),
                    size,
                    rgba,
                });
                self.steps.push(DrawStep::Image(self.images.len() - 1));
            }
            Shape::Chessboard { rect, squares } => self.chessboard(rect, *squares, map).map_err(tessellation)?,
        }
        Ok(())
    }

    /// Fills (if the style has a fill and the outline is closed) and strokes a polyline.
    fn outline(&mut self, points: &[[f32; 2]], closed: bool, style: &Style) -> Result<(), String> {
        let path = polyline(points, closed);
        if let (Some(fill), true) = (style.fill, closed) {
            self.fill(&path, fill)?;
        }
        if style.line_width_px > 0.0 {
            self.stroke(&path, style.line_width_px as f32, style.color)?;
        }
        Ok(())
    }

    fn fill(&mut self, path: &Path, color: Rgba) -> Result<(), String> {
        let color = to_float(color);
        let mut buffers = VertexBuffers::<Vertex, u32>::new();
        FillTessellator::new()
            .tessellate_path(
                path,
                &FillOptions::tolerance(TOLERANCE_PX),
                &mut BuffersBuilder::new(&mut buffers, |v: FillVertex| Vertex {
                    position: v.position().to_array(),
                    color,
                }),
            )
            .map_err(|e| format!("{e:?}"))?;
        self.append(buffers);
        Ok(())
    }

    fn stroke(&mut self, path: &Path, width: f32, color: Rgba) -> Result<(), String> {
        let color = to_float(color);
        let mut buffers = VertexBuffers::<Vertex, u32>::new();
        let options = StrokeOptions::tolerance(TOLERANCE_PX)
            .with_line_width(width)
            .with_line_join(LineJoin::Round);
        StrokeTessellator::new()
            .tessellate_path(
                path,
                &options,
                &mut BuffersBuilder::new(&mut buffers, |v: StrokeVertex| Vertex {
                    position: v.position().to_array(),
                    color,
                }),
            )
            .map_err(|e| format!("{e:?}"))?;
        self.append(buffers);
        Ok(())
    }

    /// Appends tessellated geometry, offsetting its indices.
    fn append(&mut self, buffers: VertexBuffers<Vertex, u32>) {
        let offset = self.vertices.len() as u32;
        self.vertices.extend(buffers.vertices);
        self.indices.extend(buffers.indices.into_iter().map(|i| i + offset));
    }

    /// A shaft and a filled triangular head at `to`.
    fn arrow(&mut self, from: [f32; 2], to: [f32; 2], style: &Style) -> Result<(), String> {
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        let length = dx.hypot(dy);
        if length < 1e-3 {
            return Ok(());
        }
        let (ux, uy) = (dx / length, dy / length);
        let width = style.line_width_px as f32;
        let head = (4.0 * width).max(12.0).min(length);
        let base = [to[0] - ux * head, to[1] - uy * head];
        self.stroke(&polyline(&[from, base], false), width, style.color)?;
        let half = head * 0.5;
        let triangle = [
            to,
            [base[0] - uy * half, base[1] + ux * half],
            [base[0] + uy * half, base[1] - ux * half],
        ];
        self.fill(&polyline(&triangle, true), style.color)
    }

    /// Black and white squares over `rect`, the top-left one black.
    fn chessboard(
        &mut self,
        rect: &[f64; 4],
        squares: [u32; 2],
        map: impl Fn([f64; 2]) -> [f32; 2],
    ) -> Result<(), String> {
        let [x, y, w, h] = *rect;
        let [columns, rows] = squares;
        let (sw, sh) = (w / f64::from(columns), h / f64::from(rows));
        for row in 0..rows {
            for column in 0..columns {
                let color = if (row + column) % 2 == 0 {
                    [0, 0, 0, 255]
                } else {
                    [255, 255, 255, 255]
                };
                let square = [x + sw * f64::from(column), y + sh * f64::from(row), sw, sh];
                let corners = rect_corners(&square).map(&map);
                self.fill(&polyline(&corners, true), color)?;
            }
        }
        Ok(())
    }
}

fn polyline(points: &[[f32; 2]], closed: bool) -> Path {
    let mut builder = Path::builder();
    if let Some((first, rest)) = points.split_first() {
        builder.begin(point(first[0], first[1]));
        for p in rest {
            builder.line_to(point(p[0], p[1]));
        }
        builder.end(closed);
    }
    builder.build()
}

/// Highlighted items are wider and brighter.
fn emphasised(style: &Style, emphasis: Emphasis) -> Style {
    match emphasis {
        Emphasis::Highlight => Style {
            line_width_px: style.line_width_px * HIGHLIGHT_WIDTH_FACTOR,
            color: brighter(style.color),
            ..*style
        },
        Emphasis::Normal | Emphasis::Blink => *style,
    }
}

fn brighter(color: Rgba) -> Rgba {
    let [r, g, b, a] = color;
    let lift = |c: u8| c.saturating_add((255 - c) / 3);
    [lift(r), lift(g), lift(b), a]
}

fn to_float(color: Rgba) -> [f32; 4] {
    color.map(|c| f32::from(c) / 255.0)
}

/// Decodes a base64 PNG into RGBA8.
fn decode_png(png_base64: &str) -> Result<((u32, u32), Vec<u8>), String> {
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(png_base64.trim())
        .map_err(|e| format!("not base64: {e}"))?;
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let mut pixels = vec![0; reader.output_buffer_size().ok_or("the image is too large")?];
    let frame = reader.next_frame(&mut pixels).map_err(|e| e.to_string())?;
    let pixels = &pixels[..frame.buffer_size()];
    let rgba: Vec<u8> = match frame.color_type {
        png::ColorType::Rgba => pixels.to_vec(),
        png::ColorType::Rgb => pixels.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect(),
        png::ColorType::GrayscaleAlpha => pixels.chunks_exact(2).flat_map(|p| [p[0], p[0], p[0], p[1]]).collect(),
        png::ColorType::Grayscale => pixels.iter().flat_map(|&g| [g, g, g, 255]).collect(),
        png::ColorType::Indexed => return Err("palette images were not expanded".into()),
    };
    Ok(((frame.width, frame.height), rgba))
}

#[cfg(test)]
mod tests {
    use super::*;
    use folio_core::overlay::Frame;

    fn item(id: &str, shape: Shape, emphasis: Emphasis) -> Item {
        Item {
            id: id.into(),
            shape,
            frame: Frame::Projector,
            style: Style::default(),
            emphasis,
        }
    }

    #[test]
    fn blinking_items_come_and_go_and_labels_become_text() {
        let scene = Scene {
            items: vec![
                item(
                    "box",
                    Shape::Box {
                        rect: [10.0, 50.0, 100.0, 80.0],
                        label: Some("7".into()),
                    },
                    Emphasis::Normal,
                ),
                item(
                    "arrow",
                    Shape::Arrow {
                        from: [0.0, 0.0],
                        to: [50.0, 0.0],
                    },
                    Emphasis::Blink,
                ),
            ],
            ..Scene::default()
        };
        let on = SceneMesh::build(&scene, true).unwrap();
        let off = SceneMesh::build(&scene, false).unwrap();
        assert!(on.indices.len() > off.indices.len() && !off.indices.is_empty());
        assert_eq!(on.texts.len(), 1);
        assert_eq!(on.texts[0].text, "7");
        assert!(on.texts[0].at[1] < 50.0, "the label sits above the box");
        assert!(on.indices.iter().all(|&i| (i as usize) < on.vertices.len()));
    }

    #[test]
    fn a_broken_image_is_refused_naming_the_item() {
        let scene = Scene {
            items: vec![item(
                "document",
                Shape::Image {
                    rect: [0.0, 0.0, 10.0, 10.0],
                    png_base64: "bm90IGEgcG5n".into(),
                },
                Emphasis::Normal,
            )],
            ..Scene::default()
        };
        let err = SceneMesh::build(&scene, true).unwrap_err().to_string();
        assert!(err.contains("item 'document'") && err.contains("PNG"), "{err}");
    }
}
