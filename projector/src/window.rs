//! The projector's fullscreen window: borderless on the chosen monitor, sized to it explicitly
//! (under a bare X server without a window manager, fullscreen alone leaves the default size),
//! vsync, and a redraw only when something changes: a new scene, a resize, or a blink.

use crate::render::{multisample_target, Gpu, RenderError, SceneRenderer};
use folio_core::overlay::{Emphasis, Scene};
use std::sync::Arc;
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::{Fullscreen, Window, WindowId};

/// Blinking items are shown and hidden this often.
const BLINK_PERIOD: Duration = Duration::from_millis(500);

/// Runs the fullscreen projector showing `scene` on monitor `monitor` (0: the first) until the
/// window is closed.
pub fn run_fullscreen(scene: Scene, monitor: usize) -> anyhow::Result<()> {
    let event_loop = EventLoop::new()?;
    let mut app = Projector {
        scene,
        monitor,
        state: None,
        blink_on: true,
        next_blink: Instant::now() + BLINK_PERIOD,
        failure: None,
    };
    event_loop.run_app(&mut app)?;
    match app.failure {
        Some(error) => Err(error),
        None => Ok(()),
    }
}

/// The window and what draws into it.
struct Surface {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    gpu: Gpu,
    renderer: SceneRenderer,
    multisampled: wgpu::TextureView,
}

struct Projector {
    scene: Scene,
    monitor: usize,
    state: Option<Surface>,
    blink_on: bool,
    next_blink: Instant,
    failure: Option<anyhow::Error>,
}

impl Projector {
    fn open(&self, event_loop: &ActiveEventLoop) -> anyhow::Result<Surface> {
        let monitors: Vec<_> = event_loop.available_monitors().collect();
        let monitor = monitors
            .get(self.monitor)
            .cloned()
            .or_else(|| event_loop.primary_monitor())
            .ok_or_else(|| anyhow::anyhow!("no monitor found"))?;
        if self.monitor >= monitors.len() {
            tracing::warn!(
                "monitor {} does not exist ({} found); using the primary one",
                self.monitor,
                monitors.len()
            );
        }
        let attributes = Window::default_attributes()
            .with_title("Folio projector")
            .with_decorations(false)
            .with_inner_size(monitor.size())
            .with_position(monitor.position())
            .with_fullscreen(Some(Fullscreen::Borderless(Some(monitor.clone()))));
        let window = Arc::new(event_loop.create_window(attributes)?);
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
            event_loop.owned_display_handle(),
        )));
        let surface = instance.create_surface(window.clone())?;
        let gpu = Gpu::open(&instance, Some(&surface))?;
        let capabilities = surface.get_capabilities(&gpu.adapter);
        // A format without sRGB encoding, as the headless frames use: colours pass unchanged.
        let format = capabilities
            .formats
            .iter()
            .copied()
            .find(|f| !f.is_srgb())
            .or_else(|| capabilities.formats.first().copied())
            .ok_or_else(|| RenderError::Device("the surface supports no format".into()))?;
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::Fifo,
            alpha_mode: wgpu::CompositeAlphaMode::Auto,
            view_formats: vec![],
            desired_maximum_frame_latency: 2,
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(&gpu.device, &config);
        let renderer = SceneRenderer::new(&gpu, format);
        let multisampled = multisample_target(&gpu.device, format, (config.width, config.height));
        tracing::info!(
            "projector window {}x{} on monitor {:?}",
            config.width,
            config.height,
            monitor.name()
        );
        Ok(Surface {
            window,
            surface,
            config,
            gpu,
            renderer,
            multisampled,
        })
    }

    fn has_blinking_items(&self) -> bool {
        self.scene.items.iter().any(|item| item.emphasis == Emphasis::Blink)
    }
}

impl Surface {
    fn resize(&mut self, width: u32, height: u32) {
        self.config.width = width.max(1);
        self.config.height = height.max(1);
        self.surface.configure(&self.gpu.device, &self.config);
        self.multisampled = multisample_target(
            &self.gpu.device,
            self.config.format,
            (self.config.width, self.config.height),
        );
    }

    fn draw(&mut self, scene: &Scene, blink_on: bool) -> Result<(), RenderError> {
        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(frame) | wgpu::CurrentSurfaceTexture::Suboptimal(frame) => frame,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.gpu.device, &self.config);
                self.window.request_redraw();
                return Ok(());
            }
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                self.window.request_redraw();
                return Ok(());
            }
            wgpu::CurrentSurfaceTexture::Validation => {
                return Err(RenderError::Device("the surface texture failed validation".into()))
            }
        };
        let view = frame.texture.create_view(&Default::default());
        let commands = self.renderer.draw(
            &self.gpu,
            scene,
            blink_on,
            (&self.multisampled, &view),
            (self.config.width, self.config.height),
        )?;
        self.gpu.queue.submit([commands]);
        self.window.pre_present_notify();
        self.gpu.queue.present(frame);
        Ok(())
    }
}

impl ApplicationHandler for Projector {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.state.is_some() {
            return;
        }
        match self.open(event_loop) {
            Ok(state) => {
                state.window.request_redraw();
                self.state = Some(state);
            }
            Err(error) => {
                self.failure = Some(error);
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(state) = &mut self.state else { return };
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                state.resize(size.width, size.height);
                state.window.request_redraw();
            }
            WindowEvent::RedrawRequested => {
                if let Err(error) = state.draw(&self.scene, self.blink_on) {
                    tracing::error!("drawing failed: {error}");
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        if !self.has_blinking_items() {
            event_loop.set_control_flow(ControlFlow::Wait);
            return;
        }
        let now = Instant::now();
        if now >= self.next_blink {
            self.blink_on = !self.blink_on;
            self.next_blink = now + BLINK_PERIOD;
            if let Some(state) = &self.state {
                state.window.request_redraw();
            }
        }
        event_loop.set_control_flow(ControlFlow::WaitUntil(self.next_blink));
    }
}
