//! The library side of the `folio` command: what the operator console and the batch
//! subcommands share. So far, the session store.
//!
//! | module | job |
//! |---|---|
//! | `session::store` | the SQLite session store: sessions, fragments, poses, placements, decisions and the calibration each used, every change committed before it is shown |

pub mod session;
