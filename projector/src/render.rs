//! Draws a scene with wgpu: coloured triangles and textured image quads with 4× multisampling
//! (anti-aliased edges), then text with glyphon and the bundled DejaVu Sans. [`Headless`]
//! renders into a texture and reads it back, for `--headless`, the tests and the virtual
//! workcell.

use crate::mesh::{DrawStep, ImageQuad, SceneMesh, TextRun, Vertex};
use folio_core::overlay::Scene;
use glyphon::{
    Attrs, Buffer, Cache, Color, ColorMode, Family, FontSystem, Metrics, Resolution, Shaping, SwashCache, TextArea,
    TextAtlas, TextBounds, TextRenderer, Viewport,
};
use wgpu::util::DeviceExt;

/// Samples per pixel.
pub const SAMPLE_COUNT: u32 = 4;

/// The format frames are drawn in: colours pass through unchanged, so a pixel of the PNG has
/// exactly the RGB values the scene asked for.
pub const FRAME_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// The font every text is drawn in (DejaVu Sans, Bitstream Vera licence; see
/// `assets/DejaVuSans-LICENSE.txt`).
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

const COLOR_SHADER: &str = r#"
struct Frame { size: vec2<f32>, pad: vec2<f32> };
@group(0) @binding(0) var<uniform> frame: Frame;

struct Out { @builtin(position) position: vec4<f32>, @location(0) color: vec4<f32> };

// Projector pixel p has its centre at p + 0.5 in framebuffer coordinates.
fn to_clip(p: vec2<f32>) -> vec4<f32> {
    let q = (p + vec2<f32>(0.5, 0.5)) / frame.size;
    return vec4<f32>(q.x * 2.0 - 1.0, 1.0 - q.y * 2.0, 0.0, 1.0);
}

@vertex fn vs(@location(0) position: vec2<f32>, @location(1) color: vec4<f32>) -> Out {
    return Out(to_clip(position), color);
}

@fragment fn fs(in: Out) -> @location(0) vec4<f32> { return in.color; }

struct ImageOut { @builtin(position) position: vec4<f32>, @location(0) uv: vec2<f32> };
@group(1) @binding(0) var image: texture_2d<f32>;
@group(1) @binding(1) var image_sampler: sampler;

@vertex fn image_vs(@location(0) position: vec2<f32>, @location(1) uv: vec2<f32>) -> ImageOut {
    return ImageOut(to_clip(position), uv);
}

@fragment fn image_fs(in: ImageOut) -> @location(0) vec4<f32> {
    return textureSample(image, image_sampler, in.uv);
}
"#;

/// Why a frame cannot be drawn.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No GPU (or software rasteriser) is available.
    #[error("no graphics adapter: {0} (install mesa-vulkan-drivers for the software one)")]
    NoAdapter(String),
    /// The adapter refused a device.
    #[error("cannot open the graphics device: {0}")]
    Device(String),
    /// The scene cannot be turned into geometry.
    #[error(transparent)]
    Mesh(#[from] crate::mesh::MeshError),
    /// Text layout failed.
    #[error("text: {0}")]
    Text(String),
    /// Reading the frame back failed.
    #[error("reading the frame back: {0}")]
    Readback(String),
}

/// The GPU adapter, device and queue.
pub struct Gpu {
    /// The adapter (lavapipe where there is no GPU).
    pub adapter: wgpu::Adapter,
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
}

impl Gpu {
    /// Opens the first adapter (`WGPU_BACKEND` may choose; lavapipe where there is no GPU).
    pub fn open(instance: &wgpu::Instance, surface: Option<&wgpu::Surface<'_>>) -> Result<Self, RenderError> {
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            compatible_surface: surface,
            ..Default::default()
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        tracing::info!("graphics adapter: {}", adapter.get_info().name);
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor::default()))
            .map_err(|e| RenderError::Device(e.to_string()))?;
        Ok(Self { adapter, device, queue })
    }
}

/// Pipelines, the font and the glyph atlas: everything that outlives one frame.
pub struct SceneRenderer {
    color_pipeline: wgpu::RenderPipeline,
    image_pipeline: wgpu::RenderPipeline,
    frame_layout: wgpu::BindGroupLayout,
    image_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    font_system: FontSystem,
    swash_cache: SwashCache,
    viewport: Viewport,
    atlas: TextAtlas,
    text_renderer: TextRenderer,
    format: wgpu::TextureFormat,
}

fn multisample() -> wgpu::MultisampleState {
    wgpu::MultisampleState {
        count: SAMPLE_COUNT,
        mask: !0,
        alpha_to_coverage_enabled: false,
    }
}

impl SceneRenderer {
    /// Builds the pipelines for frames of `format`.
    pub fn new(gpu: &Gpu, format: wgpu::TextureFormat) -> Self {
        let device = &gpu.device;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("overlay shader"),
            source: wgpu::ShaderSource::Wgsl(COLOR_SHADER.into()),
        });
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame size"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let image_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("image"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let color_pipeline = pipeline(
            device,
            &shader,
            &[Some(&frame_layout)],
            ("vs", "fs"),
            &wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x4],
            std::mem::size_of::<Vertex>() as u64,
            format,
        );
        let image_pipeline = pipeline(
            device,
            &shader,
            &[Some(&frame_layout), Some(&image_layout)],
            ("image_vs", "image_fs"),
            &wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2],
            std::mem::size_of::<ImageVertex>() as u64,
            format,
        );
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("image sampler"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let mut font_system = FontSystem::new_with_fonts([glyphon::fontdb::Source::Binary(std::sync::Arc::new(FONT))]);
        font_system.db_mut().set_sans_serif_family("DejaVu Sans");
        let cache = Cache::new(device);
        let viewport = Viewport::new(device, &cache);
        let mut atlas = TextAtlas::with_color_mode(device, &gpu.queue, &cache, format, ColorMode::Web);
        let text_renderer = TextRenderer::new(&mut atlas, device, multisample(), None);
        Self {
            color_pipeline,
            image_pipeline,
            frame_layout,
            image_layout,
            sampler,
            font_system,
            swash_cache: SwashCache::new(),
            viewport,
            atlas,
            text_renderer,
            format,
        }
    }

    /// The format the pipelines draw into.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.format
    }

    /// Records the frame of `scene` into `target` (a multisampled view) resolved into `resolve`.
    pub fn draw(
        &mut self,
        gpu: &Gpu,
        scene: &Scene,
        blink_on: bool,
        (target, resolve): (&wgpu::TextureView, &wgpu::TextureView),
        (width, height): (u32, u32),
    ) -> Result<wgpu::CommandBuffer, RenderError> {
        let device = &gpu.device;
        let mesh = SceneMesh::build(scene, blink_on)?;
        let frame_size = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("frame size"),
            contents: bytemuck::cast_slice(&[width as f32, height as f32, 0.0, 0.0]),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let frame_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame size"),
            layout: &self.frame_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: frame_size.as_entire_binding(),
            }],
        });
        let buffers = (!mesh.indices.is_empty()).then(|| {
            let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("overlay vertices"),
                contents: bytemuck::cast_slice(&mesh.vertices),
                usage: wgpu::BufferUsages::VERTEX,
            });
            let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("overlay indices"),
                contents: bytemuck::cast_slice(&mesh.indices),
                usage: wgpu::BufferUsages::INDEX,
            });
            (vertices, indices)
        });
        let images: Vec<(wgpu::Buffer, wgpu::BindGroup)> =
            mesh.images.iter().map(|image| self.upload(gpu, image)).collect();
        self.prepare_text(gpu, &mesh.texts, (width, height))?;
        let background = scene.background.map(|c| f64::from(c) / 255.0);
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("overlay") });
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("overlay"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: Some(resolve),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: background[0],
                            g: background[1],
                            b: background[2],
                            a: background[3],
                        }),
                        store: wgpu::StoreOp::Discard,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &frame_group, &[]);
            for step in &mesh.steps {
                match step {
                    DrawStep::Triangles(range) => {
                        if let Some((vertices, indices)) = &buffers {
                            pass.set_pipeline(&self.color_pipeline);
                            pass.set_vertex_buffer(0, vertices.slice(..));
                            pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
                            pass.draw_indexed(range.clone(), 0, 0..1);
                        }
                    }
                    DrawStep::Image(index) => {
                        let (quad, group) = &images[*index];
                        pass.set_pipeline(&self.image_pipeline);
                        pass.set_bind_group(1, group, &[]);
                        pass.set_vertex_buffer(0, quad.slice(..));
                        pass.draw(0..6, 0..1);
                    }
                }
            }
            self.text_renderer
                .render(&self.atlas, &self.viewport, &mut pass)
                .map_err(|e| RenderError::Text(e.to_string()))?;
        }
        Ok(encoder.finish())
    }

    /// An image's texture and its two triangles.
    fn upload(&self, gpu: &Gpu, image: &ImageQuad) -> (wgpu::Buffer, wgpu::BindGroup) {
        let device = &gpu.device;
        let (w, h) = image.size;
        let texture = device.create_texture_with_data(
            &gpu.queue,
            &wgpu::TextureDescriptor {
                label: Some("overlay image"),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba8Unorm,
                usage: wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            &image.rgba,
        );
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("overlay image"),
            layout: &self.image_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        });
        // Pixel centres of the image's corner pixels sit half a pixel inside its rectangle.
        let [tl, tr, br, bl] = image.corners.map(|[x, y]| [x - 0.5, y - 0.5]);
        let v = |position: [f32; 2], uv: [f32; 2]| ImageVertex { position, uv };
        let quad = [
            v(tl, [0.0, 0.0]),
            v(tr, [1.0, 0.0]),
            v(br, [1.0, 1.0]),
            v(tl, [0.0, 0.0]),
            v(br, [1.0, 1.0]),
            v(bl, [0.0, 1.0]),
        ];
        let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("overlay image quad"),
            contents: bytemuck::cast_slice(&quad),
            usage: wgpu::BufferUsages::VERTEX,
        });
        (buffer, group)
    }

    /// Lays out and uploads the frame's text.
    fn prepare_text(&mut self, gpu: &Gpu, texts: &[TextRun], (width, height): (u32, u32)) -> Result<(), RenderError> {
        self.viewport.update(&gpu.queue, Resolution { width, height });
        let buffers: Vec<Buffer> = texts
            .iter()
            .map(|run| {
                let mut buffer = Buffer::new(&mut self.font_system, Metrics::new(run.size_px, run.size_px * 1.25));
                buffer.set_size(None, None);
                buffer.set_text(
                    &run.text,
                    &Attrs::new().family(Family::SansSerif),
                    Shaping::Advanced,
                    None,
                );
                buffer.shape_until_scroll(&mut self.font_system, false);
                buffer
            })
            .collect();
        let areas = texts.iter().zip(&buffers).map(|(run, buffer)| {
            let [r, g, b, a] = run.color;
            TextArea {
                buffer,
                left: run.at[0],
                top: run.at[1],
                scale: 1.0,
                bounds: TextBounds {
                    left: 0,
                    top: 0,
                    right: width as i32,
                    bottom: height as i32,
                },
                default_color: Color::rgba(r, g, b, a),
                custom_glyphs: &[],
            }
        });
        self.text_renderer
            .prepare(
                &gpu.device,
                &gpu.queue,
                &mut self.font_system,
                &mut self.atlas,
                &self.viewport,
                areas,
                &mut self.swash_cache,
            )
            .map_err(|e| RenderError::Text(e.to_string()))
    }
}

/// One vertex of the image pipeline.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ImageVertex {
    position: [f32; 2],
    uv: [f32; 2],
}

fn pipeline(
    device: &wgpu::Device,
    shader: &wgpu::ShaderModule,
    layouts: &[Option<&wgpu::BindGroupLayout>],
    (vertex_entry, fragment_entry): (&str, &str),
    attributes: &[wgpu::VertexAttribute],
    stride: u64,
    format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(vertex_entry),
        bind_group_layouts: layouts,
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(vertex_entry),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some(vertex_entry),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: stride,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes,
            })],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: None,
        multisample: multisample(),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some(fragment_entry),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The multisampled colour target a frame of `size` is drawn into before it is resolved.
pub fn multisample_target(
    device: &wgpu::Device,
    format: wgpu::TextureFormat,
    (width, height): (u32, u32),
) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("multisampled frame"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: SAMPLE_COUNT,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
        .create_view(&Default::default())
}

/// Renders scenes into an offscreen texture and reads the pixels back.
pub struct Headless {
    gpu: Gpu,
    renderer: SceneRenderer,
    size: (u32, u32),
}

/// A frame read back: RGBA8, row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// RGBA8 pixels.
    pub rgba: Vec<u8>,
}

impl Frame {
    /// The pixel at (x, y).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let at = ((y * self.width + x) * 4) as usize;
        [self.rgba[at], self.rgba[at + 1], self.rgba[at + 2], self.rgba[at + 3]]
    }

    /// Writes the frame as a PNG.
    pub fn save_png(&self, path: &std::path::Path) -> anyhow::Result<()> {
        let file = std::fs::File::create(path).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), self.width, self.height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&self.rgba)?;
        writer.finish()?;
        Ok(())
    }
}

impl Headless {
    /// A headless renderer of `width`×`height` frames.
    pub fn new(width: u32, height: u32) -> Result<Self, RenderError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let gpu = Gpu::open(&instance, None)?;
        let renderer = SceneRenderer::new(&gpu, FRAME_FORMAT);
        Ok(Self {
            gpu,
            renderer,
            size: (width, height),
        })
    }

    /// Draws a scene (blinking items shown) and reads the frame back.
    pub fn render(&mut self, scene: &Scene) -> Result<Frame, RenderError> {
        let (width, height) = self.size;
        let device = &self.gpu.device;
        let resolved = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("headless frame"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: FRAME_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let views = (
            multisample_target(device, FRAME_FORMAT, (width, height)),
            resolved.create_view(&Default::default()),
        );
        let commands = self
            .renderer
            .draw(&self.gpu, scene, true, (&views.0, &views.1), (width, height))?;
        let row_bytes = width * 4;
        let padded_row = row_bytes.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: u64::from(padded_row * height),
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
        encoder.copy_texture_to_buffer(
            resolved.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded_row),
                    rows_per_image: Some(height),
                },
            },
            resolved.size(),
        );
        self.gpu.queue.submit([commands, encoder.finish()]);
        let slice = readback.slice(..);
        let (sender, receiver) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |result| {
            let _ = sender.send(result);
        });
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        receiver
            .recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mapped = slice
            .get_mapped_range()
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut rgba = Vec::with_capacity((row_bytes * height) as usize);
        for row in mapped.chunks_exact(padded_row as usize) {
            rgba.extend_from_slice(&row[..row_bytes as usize]);
        }
        drop(mapped);
        readback.unmap();
        self.renderer.atlas.trim();
        Ok(Frame { width, height, rgba })
    }
}
