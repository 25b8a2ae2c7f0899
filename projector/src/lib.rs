//! Folio's projector: draws the guidance overlay (the overlay protocol of `folio-core`) on the
//! table.
//!
//! | module | job |
//! |---|---|
//! | `mesh` | a scene as triangles (lyon tessellation), image quads and text runs in projector pixels |
//! | `render` | wgpu pipelines with 4× multisampling, glyphon text, and the headless renderer |
//! | `window` | the fullscreen borderless window on a chosen monitor, redrawn on change and blink |
//! | `server` | the overlay socket: one console at a time, every message checked |

pub mod mesh;
pub mod render;
pub mod server;
pub mod window;
