//! A reconstruction session: what was detected, located, placed and decided, kept so that an
//! interrupted session resumes exactly where it stopped, and the state machine that runs it.

pub mod engine;
pub mod picture;
pub mod store;
pub mod view;
