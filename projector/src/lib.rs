//! Folio's projector: draws the guidance overlay (the overlay protocol of `folio-core`) on the
//! table.
//!
//! | module | job |
//! |---|---|
//! | `mesh` | a scene as anti-aliased triangles (lyon tessellation), image quads and text runs, cached per item |
//! | `damage` | which rectangle of the kept frame changed and must be drawn again |
//! | `render` | wgpu pipelines, buffers and images kept between frames, and the headless renderer |
//! | `text` | glyphon text in the bundled DejaVu Sans, shaped lines kept between frames |
//! | `window` | the fullscreen borderless window on a chosen monitor, redrawn on change and blink |
//! | `server` | the overlay socket: one console at a time, every message checked |
//! | `showing` | the idle screen, and how a message changes the scene |
//! | `headless_server` | the socket served without a window, each frame written to a PNG (the virtual workcell's projector) |

pub mod damage;
pub mod headless_server;
pub mod mesh;
pub mod render;
pub mod server;
pub mod showing;
pub mod text;
pub mod window;
