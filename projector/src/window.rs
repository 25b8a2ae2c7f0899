//! The projector's fullscreen window: borderless on the chosen monitor, sized to it explicitly
//! (under a bare X server without a window manager, fullscreen alone leaves the default size),
//! vsync, and a redraw only when something changes: a new scene, a resize, or a blink.

use crate::render::{Gpu, RenderError, SceneRenderer};
use crate::server::{self, ServerEvent, Timeouts};
use crate::showing::{apply_message, idle_scene};
use folio_core::overlay::{Emphasis, Message, Reply, Scene};
use std::os::unix::net::UnixListener;
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::{Fullscreen, Window, WindowId};

/// Blinking items are shown and hidden this often.
const BLINK_PERIOD: Duration = Duration::from_millis(500);

/// Runs the fullscreen projector on monitor `monitor` (0: the first) until the window is
/// closed, showing `scene` (or the idle screen) and, with `socket`, whatever consoles send there.
pub fn run_fullscreen(
    scene: Option<Scene>,
    monitor: usize,
    socket: Option<(UnixListener, Timeouts)>,
) -> anyhow::Result<()> {
    let event_loop = EventLoop::<ServerEvent>::with_user_event().build()?;
    if let Some((listener, timeouts)) = socket {
        let proxy = event_loop.create_proxy();
        std::thread::spawn(move || server::serve(listener, timeouts, move |event| proxy.send_event(event).is_ok()));
    }
    let mut app = Projector {
        scene: scene.unwrap_or_else(idle_scene),
        monitor,
        state: None,
        blink_on: true,
        next_blink: Instant::now() + BLINK_PERIOD,
        waiting: Vec::new(),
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
}

struct Projector {
    scene: Scene,
    monitor: usize,
    state: Option<Surface>,
    blink_on: bool,
    next_blink: Instant,
    /// Replies to send once the next frame is on screen.
    waiting: Vec<mpsc::Sender<Reply>>,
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
        anyhow::ensure!(
            capabilities.usages.contains(wgpu::TextureUsages::COPY_DST),
            "the window's surface does not accept copies ({:?}), which the renderer's kept frame needs",
            capabilities.usages
        );
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            // Frames are drawn into the renderer's canvas and copied to the screen.
            usage: wgpu::TextureUsages::COPY_DST,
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
    }

    /// Draws and presents a frame; `false` when the surface was not ready and a redraw is
    /// asked for instead.
    fn draw(&mut self, scene: &Scene, blink_on: bool) -> Result<bool, RenderError> {
        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(frame) | wgpu::CurrentSurfaceTexture::Suboptimal(frame) => frame,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.gpu.device, &self.config);
                self.window.request_redraw();
                return Ok(false);
            }
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                self.window.request_redraw();
                return Ok(false);
            }
            wgpu::CurrentSurfaceTexture::Validation => {
                return Err(RenderError::Device("the surface texture failed validation".into()))
            }
        };
        let size = (self.config.width, self.config.height);
        let (mut encoder, canvas) = self.renderer.draw(&self.gpu, scene, blink_on, size)?;
        encoder.copy_texture_to_texture(canvas.as_image_copy(), frame.texture.as_image_copy(), canvas.size());
        self.gpu.queue.submit([encoder.finish()]);
        self.window.pre_present_notify();
        self.gpu.queue.present(frame);
        Ok(true)
    }
}

impl Projector {
    /// Applies a console's message; the reply waits for the frame that shows it.
    fn receive(&mut self, message: Message, reply: mpsc::Sender<Reply>) {
        let outcome = apply_message(&mut self.scene, message);
        match outcome {
            Ok(()) => {
                self.waiting.push(reply);
                if let Some(state) = &self.state {
                    state.window.request_redraw();
                }
            }
            Err(error) => {
                tracing::error!("overlay update refused: {error}");
                let _ = reply.send(Reply::Error {
                    message: error.to_string(),
                });
            }
        }
    }
}

impl ApplicationHandler<ServerEvent> for Projector {
    fn user_event(&mut self, _event_loop: &ActiveEventLoop, event: ServerEvent) {
        match event {
            ServerEvent::Message(message, reply) => self.receive(message, reply),
            ServerEvent::ClientGone => {
                tracing::info!("the console went away: idle screen");
                self.scene = idle_scene();
                if let Some(state) = &self.state {
                    state.window.request_redraw();
                }
            }
        }
    }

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
                let reply = match state.draw(&self.scene, self.blink_on) {
                    Ok(false) => return,
                    Ok(true) => Reply::Ok,
                    Err(error) => {
                        tracing::error!("drawing failed: {error}");
                        Reply::Error {
                            message: error.to_string(),
                        }
                    }
                };
                for waiting in self.waiting.drain(..) {
                    let _ = waiting.send(reply.clone());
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
