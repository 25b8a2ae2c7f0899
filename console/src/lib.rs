//! The library side of the `folio` command: what the operator console and the batch
//! subcommands share: the configuration and the session store.
//!
//! | module | job |
//! |---|---|
//! | `config` | the console's TOML configuration, layered and checked, and the frame source it names |
//! | `session::store` | the SQLite session store: sessions, fragments, poses, placements, decisions and the calibration each used, every change committed before it is shown |

pub mod config;
pub mod session;
