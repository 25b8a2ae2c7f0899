//! Folio's damaged-fragment robustness benchmark, after the published study: fragments torn
//! digitally from real reference pages ([`tear`]), damaged by burns, stains and crumpling
//! ([`damage`]), rotated or scaled ([`experiment`]), located by every method, and graded
//! ([`metrics`]) into failure tables and plots beside the study's numbers ([`report`]).

pub mod bench;
pub mod contact_sheet;
pub mod damage;
pub mod documents;
pub mod error;
pub mod experiment;
pub mod metrics;
pub mod noise;
pub mod report;
pub mod segmentation;
pub mod study;
pub mod table_scene;
pub mod tear;

pub use error::EvalError;
