//! The library side of the `folio` command: the operator console and what it shares with
//! the batch subcommands: the configuration and the session.
//!
//! | module | job |
//! |---|---|
//! | `config` | the console's TOML configuration, layered and checked, and the frame source it names |
//! | `session::store` | the SQLite session store: sessions, fragments, poses, placements, decisions and the calibration each used, every change committed before it is shown |
//! | `session::engine` | the session's state machine: each operator command on the cell's devices and the store |
//! | `session::view` | what the panes show of a session, as plain data |
//! | `session::picture` | the panes' small pictures: cut-out, target region, the table with boxes |
//! | `tui` | the console: event loop, keys, panes, images, the worker thread, the log sink |

pub mod config;
pub mod session;
pub mod tui;
