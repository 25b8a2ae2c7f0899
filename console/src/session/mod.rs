//! A reconstruction session: what was detected, located, placed and decided, kept so that an
//! interrupted session resumes exactly where it stopped.

pub mod store;
