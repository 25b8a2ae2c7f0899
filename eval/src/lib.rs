//! Every benchmark of Folio, each a library job (settings, progress, cancel → results, and the
//! results' report folder), sharing `folio_core::stats` and one chart scaffold ([`chart`]):
//!
//! - the damaged-fragment robustness benchmark, after the published study ([`bench`]):
//!   fragments torn digitally from real reference pages ([`tear`]), damaged by burns, stains
//!   and crumpling ([`damage`]), rotated or scaled ([`experiment`]), located by every method,
//!   and graded ([`metrics`]) into failure tables and plots beside the study's numbers
//!   ([`report`], [`study`], [`contact_sheet`]);
//! - segmentation of synthetic table scenes ([`segmentation`], [`table_scene`]);
//! - the robot's placement repeatability on the simulated cell ([`robot_bench`]);
//! - test sets with their truth for `folio tear` ([`test_set`]), and the scoring of any
//!   tool's located poses against that truth ([`locate_score`]).
//!
//! The calibration solvers' benchmark against OpenCV is `folio_calib::bench`, beside the
//! solvers, so that `folio-calib bench` runs it without this crate.

pub mod bench;
pub mod chart;
pub mod contact_sheet;
pub mod damage;
pub mod documents;
pub mod error;
pub mod experiment;
pub mod locate_score;
pub mod metrics;
pub mod noise;
pub mod report;
pub mod report_breakdown;
pub mod robot_bench;
pub mod segmentation;
pub mod soak;
pub mod study;
pub mod table_scene;
pub mod tear;
pub mod test_set;

pub use error::EvalError;
