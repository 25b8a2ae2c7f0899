//! Folio's virtual workcell: a table with its ChArUco mat, a page torn into fragments lying
//! on it, a camera and a projector over it, and the simulated UR3 that moves the fragments,
//! all with known truth. The demo and the end-to-end tests run the real pipeline against it.
//!
//! | module | job |
//! |---|---|
//! | `layout` | the cell's true geometry: mat, areas, camera, projector, robot, target |
//! | `page` | one page torn into pieces that tile it |
//! | `table_mat` | the table, mat and felt as a picture; the robot's calibration target |
//! | `camera` | the simulated camera: layers, shadows, light, distortion, noise |
//! | `scatter` | the pieces laid apart in the detection area |
//! | `projector_link` | the real folio-projector run headless, its frames read back |
//! | `calibrate` | the cell calibrated from images through the library routines, checked against the truth |
//! | `cell_map` | the calibration's maps between camera pixels, table metres and projector pixels |
//! | `guidance` | the projector's guidance: boxes and numbers, the target outline and its arrow |
//! | `check` | the placement check by camera: the change a placement makes, located again |
//! | `assembly` | the virtual assembly: cut-outs at their poses over the faded template |
//! | `pipeline` | the steps on a calibrated cell: detect, locate, guide, plan a pick or a person's move, measure |
//! | `demo` | a whole reconstruction: calibrate, segment, locate, guide, place, check |
//! | `camera_source` | the world's camera behind the frame-source trait |
//! | `world` | the pieces, the simulated UR3 that holds their poses, and frames of it all |
//! | `cell_protocol` | the `folio-workcell` process's cell port: requests, replies, the truth |
//! | `cell_server` | the cell port served over a world |
//! | `remote_cell` | a client of the cell port: its camera as a frame source, the person's hands |
//! | `cell_config` | the process's TOML configuration |

pub mod assembly;
pub mod calibrate;
pub mod camera;
pub mod camera_source;
pub mod cell_config;
pub mod cell_map;
pub mod cell_protocol;
pub mod cell_server;
pub mod check;
pub mod demo;
mod error;
pub mod guidance;
pub mod layout;
pub mod page;
pub mod pipeline;
pub mod projector_link;
pub mod remote_cell;
pub mod scatter;
pub mod table_mat;
pub mod world;

pub use error::WorkcellError;
