//! The session store: one SQLite database per workspace (WAL, synchronous commits, foreign
//! keys) holding sessions, the fragments each detected, their poses, every placement with its
//! status, the operator's decisions, and the calibration each session used. Each change is
//! one transaction, committed before the call returns, so that what the console shows is on
//! disk; after a crash the store opens as it was at its last commit, and a placement that was
//! under way is reported as interrupted, never as done.
//!
//! Records are kept as the JSON of core's types (`FragmentRecord`, `PlacementRecord`, the
//! calibration file), beside the columns the store queries by; fragments' cut-outs as PNG, for
//! the assembled image of an export.

use folio_core::calibration::CalibrationFile;
use folio_core::fragment::FragmentRecord;
use folio_core::placement::{PlacedBy, PlacementError, PlacementRecord};
use folio_core::Similarity2;
use folio_workcell::assembly::virtual_assembly;
use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;
use rusqlite::{params, Connection, OptionalExtension, Transaction};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The schema this build reads and writes (SQLite's `user_version`).
pub const SCHEMA_VERSION: i64 = 1;

/// The longest record (its JSON) the store takes: a fragment's outline of many points fits
/// well within it.
pub const MAX_RECORD_BYTES: usize = 4 << 20;

/// How long a write waits for another process holding the database.
const BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// What a placement under way says once the session resumes after a crash.
pub const INTERRUPTED_BY_STOP: &str = "the console stopped during this placement";

const SCHEMA: &str = "
CREATE TABLE sessions (
    id INTEGER PRIMARY KEY,
    created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    templates TEXT NOT NULL,
    mode TEXT NOT NULL CHECK (mode IN ('manual', 'automatic')),
    calibration TEXT,
    finished_at TEXT
);
CREATE TABLE fragments (
    session INTEGER NOT NULL REFERENCES sessions(id),
    fragment INTEGER NOT NULL,
    record TEXT NOT NULL,
    cutout_png BLOB,
    PRIMARY KEY (session, fragment)
);
CREATE TABLE poses (
    session INTEGER NOT NULL,
    fragment INTEGER NOT NULL,
    template TEXT NOT NULL,
    template_t_frame TEXT NOT NULL,
    score REAL NOT NULL,
    method TEXT NOT NULL,
    PRIMARY KEY (session, fragment),
    FOREIGN KEY (session, fragment) REFERENCES fragments(session, fragment)
);
CREATE TABLE placements (
    id INTEGER PRIMARY KEY,
    session INTEGER NOT NULL REFERENCES sessions(id),
    fragment INTEGER NOT NULL,
    record TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('in_progress', 'placed', 'interrupted', 'undone')),
    note TEXT,
    started_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    ended_at TEXT
);
CREATE INDEX placements_by_session ON placements(session, status);
CREATE TABLE decisions (
    id INTEGER PRIMARY KEY,
    session INTEGER NOT NULL REFERENCES sessions(id),
    fragment INTEGER,
    kind TEXT NOT NULL CHECK (kind IN ('skip', 'undo', 'mode', 'stop')),
    detail TEXT NOT NULL,
    at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
";

/// Why the store cannot do what was asked; it names the database file.
#[derive(Debug, thiserror::Error)]
#[error("session store {path}: {problem}")]
pub struct StoreError {
    /// The database file.
    pub path: PathBuf,
    /// What went wrong.
    pub problem: String,
}

/// A session's number in its store.
pub type SessionId = i64;

/// A placement's number in its store.
pub type PlacementId = i64;

/// Who places a session's fragments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SessionMode {
    /// The operator, guided by the projector, or the robot on each request.
    Manual,
    /// The robot, every located fragment in turn.
    Automatic,
}

impl SessionMode {
    fn as_str(self) -> &'static str {
        match self {
            Self::Manual => "manual",
            Self::Automatic => "automatic",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        match text {
            "manual" => Some(Self::Manual),
            "automatic" => Some(Self::Automatic),
            _ => None,
        }
    }
}

/// Where a placement stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlacementStatus {
    /// Under way: the robot or the operator is placing it.
    InProgress,
    /// Done, and (where it could be) measured by the camera.
    Placed,
    /// Stopped before it finished: by the stop key, a lost robot or a crash.
    Interrupted,
    /// Taken back by the operator.
    Undone,
}

impl PlacementStatus {
    fn as_str(self) -> &'static str {
        match self {
            Self::InProgress => "in_progress",
            Self::Placed => "placed",
            Self::Interrupted => "interrupted",
            Self::Undone => "undone",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        match text {
            "in_progress" => Some(Self::InProgress),
            "placed" => Some(Self::Placed),
            "interrupted" => Some(Self::Interrupted),
            "undone" => Some(Self::Undone),
            _ => None,
        }
    }
}

/// What the operator decided, beside placing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DecisionKind {
    /// A fragment was skipped.
    Skip,
    /// A placement was taken back.
    Undo,
    /// The session's mode changed.
    Mode,
    /// The stop key was pressed.
    Stop,
}

impl DecisionKind {
    fn as_str(self) -> &'static str {
        match self {
            Self::Skip => "skip",
            Self::Undo => "undo",
            Self::Mode => "mode",
            Self::Stop => "stop",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        match text {
            "skip" => Some(Self::Skip),
            "undo" => Some(Self::Undo),
            "mode" => Some(Self::Mode),
            "stop" => Some(Self::Stop),
            _ => None,
        }
    }
}

/// A located fragment's pose, as the session keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredPose {
    /// The template it was located in.
    pub template: String,
    /// Camera-frame pixels to template pixels.
    #[serde(rename = "template_T_frame")]
    pub template_t_frame: Similarity2,
    /// The verification score.
    pub score: f64,
    /// The method that found it.
    pub method: String,
}

/// One placement as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredPlacement {
    /// Its number.
    pub id: PlacementId,
    /// The fragment, pose, target, who placed it and the camera's error.
    pub record: PlacementRecord,
    /// Where it stands.
    pub status: PlacementStatus,
    /// Why it was interrupted, if it was.
    pub note: Option<String>,
    /// When it began (UTC, ISO 8601).
    pub started_at: String,
    /// When it ended, if it has.
    pub ended_at: Option<String>,
}

/// One decision as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// The fragment it concerns, if one.
    pub fragment: Option<usize>,
    /// What was decided.
    pub kind: DecisionKind,
    /// In words (the new mode, the reason).
    pub detail: String,
    /// When (UTC, ISO 8601).
    pub at: String,
}

/// A session in the list of a store.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionSummary {
    /// Its number.
    pub id: SessionId,
    /// When it began (UTC, ISO 8601).
    pub created_at: String,
    /// Its templates.
    pub templates: Vec<String>,
    /// Who places.
    pub mode: SessionMode,
    /// When it was finished, if it was.
    pub finished_at: Option<String>,
}

/// Everything a session holds, to resume it or show it.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionState {
    /// The session itself.
    pub summary: SessionSummary,
    /// The calibration it used.
    pub calibration: Option<CalibrationFile>,
    /// The fragments of its last detection, by index.
    pub fragments: Vec<FragmentRecord>,
    /// Their poses, by fragment index.
    pub poses: BTreeMap<usize, StoredPose>,
    /// Its placements, oldest first.
    pub placements: Vec<StoredPlacement>,
    /// Its decisions, oldest first.
    pub decisions: Vec<Decision>,
}

impl SessionState {
    /// The fragment indices the operator skipped.
    pub fn skipped(&self) -> Vec<usize> {
        self.decisions
            .iter()
            .filter(|d| d.kind == DecisionKind::Skip)
            .filter_map(|d| d.fragment)
            .collect()
    }

    /// Fragment `fragment`'s latest placement, whatever its status.
    pub fn last_placement(&self, fragment: usize) -> Option<&StoredPlacement> {
        self.placements.iter().rev().find(|p| p.record.fragment == fragment)
    }

    /// The fragment indices placed and not undone.
    pub fn placed(&self) -> Vec<usize> {
        self.placements
            .iter()
            .filter(|p| p.status == PlacementStatus::Placed)
            .map(|p| p.record.fragment)
            .collect()
    }
}

/// The open store.
pub struct SessionStore {
    path: PathBuf,
    connection: Connection,
}

impl SessionStore {
    /// Opens (or creates) the store at `path`; a file that is not a session store, or one of
    /// another schema version, is refused and left as it is.
    pub fn open(path: &Path) -> Result<Self, StoreError> {
        let fail = |problem: String| StoreError {
            path: path.to_owned(),
            problem,
        };
        let connection = Connection::open(path).map_err(|e| fail(format!("cannot open it: {e}")))?;
        connection
            .busy_timeout(BUSY_TIMEOUT)
            .map_err(|e| fail(format!("cannot set its busy timeout: {e}")))?;
        let mode: String = connection
            .query_row("PRAGMA journal_mode = WAL", [], |row| row.get(0))
            .map_err(|e| fail(format!("it is not a readable SQLite database: {e}")))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(fail(format!(
                "it will not use write-ahead logging (journal mode {mode})"
            )));
        }
        connection
            .execute_batch("PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON;")
            .map_err(|e| fail(format!("cannot set its durability: {e}")))?;
        let version: i64 = connection
            .query_row("PRAGMA user_version", [], |row| row.get(0))
            .map_err(|e| fail(format!("cannot read its schema version: {e}")))?;
        let mut store = Self {
            path: path.to_owned(),
            connection,
        };
        match version {
            0 => store.create_schema()?,
            SCHEMA_VERSION => store.check_schema()?,
            other => {
                return Err(fail(format!(
                    "its schema version is {other}; this Folio reads version {SCHEMA_VERSION}"
                )))
            }
        }
        Ok(store)
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn fail(&self, problem: impl std::fmt::Display) -> StoreError {
        StoreError {
            path: self.path.clone(),
            problem: problem.to_string(),
        }
    }

    fn create_schema(&mut self) -> Result<(), StoreError> {
        let tables: i64 = self
            .connection
            .query_row("SELECT count(*) FROM sqlite_master", [], |row| row.get(0))
            .map_err(|e| self.fail(format!("cannot read its tables: {e}")))?;
        if tables > 0 {
            return Err(self.fail("it is an SQLite database of something else (tables, but no Folio schema)"));
        }
        let schema = format!("BEGIN; {SCHEMA} PRAGMA user_version = {SCHEMA_VERSION}; COMMIT;");
        self.connection
            .execute_batch(&schema)
            .map_err(|e| self.fail(format!("cannot create its tables: {e}")))
    }

    fn check_schema(&self) -> Result<(), StoreError> {
        for table in ["sessions", "fragments", "poses", "placements", "decisions"] {
            let found: i64 = self
                .connection
                .query_row(
                    "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = ?1",
                    [table],
                    |row| row.get(0),
                )
                .map_err(|e| self.fail(format!("cannot read its tables: {e}")))?;
            if found != 1 {
                return Err(self.fail(format!("its table {table} is missing")));
            }
        }
        Ok(())
    }

    /// Runs `change` in one transaction, committed before this returns.
    fn commit<T>(
        &mut self,
        doing: &str,
        change: impl FnOnce(&Transaction) -> Result<T, Failure>,
    ) -> Result<T, StoreError> {
        let path = self.path.clone();
        let fail = |problem: String| StoreError {
            path: path.clone(),
            problem: format!("{doing}: {problem}"),
        };
        let transaction = self.connection.transaction().map_err(|e| fail(e.to_string()))?;
        let value = change(&transaction).map_err(|failure| fail(failure.0))?;
        transaction.commit().map_err(|e| fail(e.to_string()))?;
        Ok(value)
    }

    /// Starts a session on `templates`, placing in `mode`, with the calibration it uses.
    pub fn create_session(
        &mut self,
        templates: &[String],
        mode: SessionMode,
        calibration: Option<&CalibrationFile>,
    ) -> Result<SessionId, StoreError> {
        let templates = to_json(&templates).map_err(|f| self.fail(f.0))?;
        let calibration = calibration.map(to_json).transpose().map_err(|f| self.fail(f.0))?;
        self.commit("starting a session", |tx| {
            tx.execute(
                "INSERT INTO sessions (templates, mode, calibration) VALUES (?1, ?2, ?3)",
                params![templates, mode.as_str(), calibration],
            )?;
            Ok(tx.last_insert_rowid())
        })
    }

    /// Every session, newest first.
    pub fn sessions(&self) -> Result<Vec<SessionSummary>, StoreError> {
        let read = || -> Result<Vec<SessionSummary>, Failure> {
            let mut statement = self
                .connection
                .prepare("SELECT id, created_at, templates, mode, finished_at FROM sessions ORDER BY id DESC")?;
            let rows = statement.query_map([], |row| {
                Ok((row.get(0)?, row.get(1)?, row.get(2)?, row.get(3)?, row.get(4)?))
            })?;
            rows.map(|row| summary_of(row?)).collect()
        };
        read().map_err(|failure| self.fail(format!("listing the sessions: {}", failure.0)))
    }

    /// The newest session not finished, if any: the one to resume.
    pub fn latest_open(&self) -> Result<Option<SessionId>, StoreError> {
        self.connection
            .query_row(
                "SELECT id FROM sessions WHERE finished_at IS NULL ORDER BY id DESC LIMIT 1",
                [],
                |row| row.get(0),
            )
            .optional()
            .map_err(|e| self.fail(format!("finding the open session: {e}")))
    }

    /// Records a new detection: the session's fragments that were never placed go (with
    /// their poses and cut-outs), those placed, under way or interrupted stay, since the
    /// assembly and a resumed placement need them, and `fragments` join them under indices
    /// of their own.
    pub fn set_fragments(&mut self, session: SessionId, fragments: &[FragmentRecord]) -> Result<(), StoreError> {
        let records = fragments
            .iter()
            .map(|fragment| Ok((fragment.index, to_json(fragment)?)))
            .collect::<Result<Vec<_>, Failure>>()
            .map_err(|f| self.fail(f.0))?;
        self.commit("recording a detection", |tx| {
            open_session(tx, session)?;
            let unplaced = "fragment NOT IN (SELECT fragment FROM placements WHERE session = ?1
                 AND status IN ('placed', 'in_progress', 'interrupted'))";
            tx.execute(
                &format!("DELETE FROM poses WHERE session = ?1 AND {unplaced}"),
                [session],
            )?;
            tx.execute(
                &format!("DELETE FROM fragments WHERE session = ?1 AND {unplaced}"),
                [session],
            )?;
            for (index, record) in &records {
                let added = tx.execute(
                    "INSERT OR IGNORE INTO fragments (session, fragment, record) VALUES (?1, ?2, ?3)",
                    params![session, index_value(*index)?, record],
                )?;
                if added == 0 {
                    return Err(Failure(format!(
                        "fragment {index} is placed already; a new detection needs indices of its own"
                    )));
                }
            }
            Ok(())
        })
    }

    /// Keeps a fragment's cut-out (a BGRA PNG, as `folio segment` writes them) for the
    /// session's assembled image.
    pub fn set_cutout(&mut self, session: SessionId, fragment: usize, png: &[u8]) -> Result<(), StoreError> {
        if png.len() > MAX_RECORD_BYTES {
            return Err(self.fail(format!(
                "a cut-out of {} bytes is over the {MAX_RECORD_BYTES}-byte limit",
                png.len()
            )));
        }
        self.commit("keeping a cut-out", |tx| {
            open_session(tx, session)?;
            let kept = tx.execute(
                "UPDATE fragments SET cutout_png = ?3 WHERE session = ?1 AND fragment = ?2",
                params![session, index_value(fragment)?, png],
            )?;
            if kept == 1 {
                Ok(())
            } else {
                Err(Failure(format!("session {session} has no fragment {fragment}")))
            }
        })
    }

    /// Records where a fragment was located.
    pub fn set_pose(&mut self, session: SessionId, fragment: usize, pose: &StoredPose) -> Result<(), StoreError> {
        let matrix = to_json(&pose.template_t_frame).map_err(|f| self.fail(f.0))?;
        self.commit("recording a pose", |tx| {
            open_session(tx, session)?;
            tx.execute(
                "INSERT OR REPLACE INTO poses (session, fragment, template, template_t_frame, score, method)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
                params![
                    session,
                    index_value(fragment)?,
                    pose.template,
                    matrix,
                    pose.score,
                    pose.method
                ],
            )?;
            Ok(())
        })
    }

    /// Records that a placement begins; refused while another of the session is under way.
    pub fn begin_placement(&mut self, session: SessionId, record: &PlacementRecord) -> Result<PlacementId, StoreError> {
        let json = to_json(record).map_err(|f| self.fail(f.0))?;
        self.commit("starting a placement", |tx| {
            open_session(tx, session)?;
            let busy = placement_under_way(tx, session)?;
            if let Some(other) = busy {
                return Err(Failure(format!("placement {other} is still under way")));
            }
            tx.execute(
                "INSERT INTO placements (session, fragment, record, status) VALUES (?1, ?2, ?3, 'in_progress')",
                params![session, index_value(record.fragment)?, json],
            )?;
            Ok(tx.last_insert_rowid())
        })
    }

    /// Records that a placement finished, with the camera's error where it was measured.
    pub fn finish_placement(
        &mut self,
        placement: PlacementId,
        error: Option<PlacementError>,
    ) -> Result<(), StoreError> {
        self.commit("finishing a placement", |tx| {
            let mut record: PlacementRecord = from_json(&placement_record(tx, placement)?)?;
            record.error = error;
            let json = to_json(&record)?;
            move_placement(
                tx,
                placement,
                PlacementStatus::InProgress,
                PlacementStatus::Placed,
                None,
            )?;
            tx.execute(
                "UPDATE placements SET record = ?2 WHERE id = ?1",
                params![placement, json],
            )?;
            Ok(())
        })
    }

    /// Records that a placement under way was stopped, and why.
    pub fn interrupt_placement(&mut self, placement: PlacementId, why: &str) -> Result<(), StoreError> {
        self.commit("interrupting a placement", |tx| {
            move_placement(
                tx,
                placement,
                PlacementStatus::InProgress,
                PlacementStatus::Interrupted,
                Some(why),
            )
        })
    }

    /// Takes a finished placement back, recording the decision.
    pub fn undo_placement(&mut self, placement: PlacementId, why: &str) -> Result<(), StoreError> {
        self.commit("undoing a placement", |tx| {
            move_placement(
                tx,
                placement,
                PlacementStatus::Placed,
                PlacementStatus::Undone,
                Some(why),
            )?;
            let (session, fragment): (i64, i64) = tx.query_row(
                "SELECT session, fragment FROM placements WHERE id = ?1",
                [placement],
                |row| Ok((row.get(0)?, row.get(1)?)),
            )?;
            insert_decision(tx, session, Some(fragment), DecisionKind::Undo, why)
        })
    }

    /// Records a decision (a skip, a stop; undo and mode changes record their own).
    pub fn record_decision(
        &mut self,
        session: SessionId,
        fragment: Option<usize>,
        kind: DecisionKind,
        detail: &str,
    ) -> Result<(), StoreError> {
        self.commit("recording a decision", |tx| {
            open_session(tx, session)?;
            let fragment = fragment.map(index_value).transpose()?;
            insert_decision(tx, session, fragment, kind, detail)
        })
    }

    /// Changes who places, recording the decision.
    pub fn set_mode(&mut self, session: SessionId, mode: SessionMode) -> Result<(), StoreError> {
        self.commit("changing the mode", |tx| {
            open_session(tx, session)?;
            tx.execute(
                "UPDATE sessions SET mode = ?2 WHERE id = ?1",
                params![session, mode.as_str()],
            )?;
            insert_decision(tx, session, None, DecisionKind::Mode, mode.as_str())
        })
    }

    /// Records the calibration the session uses from now on (the cell was calibrated again);
    /// refused while a placement is under way, which uses the one before.
    pub fn set_calibration(&mut self, session: SessionId, calibration: &CalibrationFile) -> Result<(), StoreError> {
        let json = to_json(calibration).map_err(|f| self.fail(f.0))?;
        self.commit("recording the calibration", |tx| {
            open_session(tx, session)?;
            let busy = placement_under_way(tx, session)?;
            if let Some(placement) = busy {
                return Err(Failure(format!("placement {placement} is under way")));
            }
            tx.execute(
                "UPDATE sessions SET calibration = ?2 WHERE id = ?1",
                params![session, json],
            )?;
            Ok(())
        })
    }

    /// Closes the session; refused while a placement is under way.
    pub fn finish_session(&mut self, session: SessionId) -> Result<(), StoreError> {
        self.commit("finishing the session", |tx| {
            open_session(tx, session)?;
            let busy: i64 = tx.query_row(
                "SELECT count(*) FROM placements WHERE session = ?1 AND status = 'in_progress'",
                [session],
                |row| row.get(0),
            )?;
            if busy > 0 {
                return Err(Failure("a placement is still under way".into()));
            }
            tx.execute(
                "UPDATE sessions SET finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') WHERE id = ?1",
                [session],
            )?;
            Ok(())
        })
    }

    /// Resumes `session` after the console stopped: a placement it left under way becomes
    /// interrupted (returned, to be reported: the fragment may still be on the cup or lie
    /// where the robot released it), then everything the session holds.
    pub fn resume(&mut self, session: SessionId) -> Result<(SessionState, Vec<StoredPlacement>), StoreError> {
        let interrupted: Vec<PlacementId> = self.commit("resuming the session", |tx| {
            open_session(tx, session)?;
            let ids = {
                let mut statement =
                    tx.prepare("SELECT id FROM placements WHERE session = ?1 AND status = 'in_progress'")?;
                let rows = statement.query_map([session], |row| row.get(0))?;
                rows.collect::<Result<Vec<PlacementId>, _>>()?
            };
            for id in &ids {
                move_placement(
                    tx,
                    *id,
                    PlacementStatus::InProgress,
                    PlacementStatus::Interrupted,
                    Some(INTERRUPTED_BY_STOP),
                )?;
            }
            Ok(ids)
        })?;
        let state = self.load(session)?;
        let reported = state
            .placements
            .iter()
            .filter(|p| interrupted.contains(&p.id))
            .cloned()
            .collect();
        Ok((state, reported))
    }

    /// Everything `session` holds.
    pub fn load(&self, session: SessionId) -> Result<SessionState, StoreError> {
        self.read_state(session)
            .map_err(|failure| self.fail(format!("reading session {session}: {}", failure.0)))
    }

    fn read_state(&self, session: SessionId) -> Result<SessionState, Failure> {
        let c = &self.connection;
        let (row, calibration): (SummaryRow, Option<String>) = c
            .query_row(
                "SELECT id, created_at, templates, mode, finished_at, calibration FROM sessions WHERE id = ?1",
                [session],
                |row| {
                    Ok((
                        (row.get(0)?, row.get(1)?, row.get(2)?, row.get(3)?, row.get(4)?),
                        row.get(5)?,
                    ))
                },
            )
            .optional()?
            .ok_or_else(|| Failure("there is no such session".into()))?;
        let summary = summary_of(row)?;
        let calibration = calibration.map(|json| from_json(&json)).transpose()?;
        let fragments = {
            let mut statement = c.prepare("SELECT record FROM fragments WHERE session = ?1 ORDER BY fragment")?;
            let rows = statement.query_map([session], |row| row.get::<_, String>(0))?;
            rows.map(|json| from_json(&json?))
                .collect::<Result<Vec<FragmentRecord>, _>>()?
        };
        let poses = {
            let mut statement =
                c.prepare("SELECT fragment, template, template_t_frame, score, method FROM poses WHERE session = ?1")?;
            let rows = statement.query_map([session], |row| {
                Ok((
                    row.get::<_, i64>(0)?,
                    row.get::<_, String>(1)?,
                    row.get::<_, String>(2)?,
                    row.get::<_, f64>(3)?,
                    row.get::<_, String>(4)?,
                ))
            })?;
            rows.map(|row| {
                let (fragment, template, matrix, score, method) = row?;
                let pose = StoredPose {
                    template,
                    template_t_frame: from_json(&matrix)?,
                    score,
                    method,
                };
                Ok((index_of(fragment)?, pose))
            })
            .collect::<Result<BTreeMap<usize, StoredPose>, Failure>>()?
        };
        let placements = {
            let mut statement = c.prepare(
                "SELECT id, record, status, note, started_at, ended_at FROM placements WHERE session = ?1 ORDER BY id",
            )?;
            let rows = statement.query_map([session], |row| {
                Ok((
                    row.get::<_, i64>(0)?,
                    row.get::<_, String>(1)?,
                    row.get::<_, String>(2)?,
                    row.get::<_, Option<String>>(3)?,
                    row.get::<_, String>(4)?,
                    row.get::<_, Option<String>>(5)?,
                ))
            })?;
            rows.map(|row| {
                let (id, record, status, note, started_at, ended_at) = row?;
                Ok(StoredPlacement {
                    id,
                    record: from_json(&record)?,
                    status: PlacementStatus::parse(&status)
                        .ok_or_else(|| Failure(format!("placement {id} has status {status:?}")))?,
                    note,
                    started_at,
                    ended_at,
                })
            })
            .collect::<Result<Vec<_>, Failure>>()?
        };
        let decisions = {
            let mut statement =
                c.prepare("SELECT fragment, kind, detail, at FROM decisions WHERE session = ?1 ORDER BY id")?;
            let rows = statement.query_map([session], |row| {
                Ok((
                    row.get::<_, Option<i64>>(0)?,
                    row.get::<_, String>(1)?,
                    row.get::<_, String>(2)?,
                    row.get::<_, String>(3)?,
                ))
            })?;
            rows.map(|row| {
                let (fragment, kind, detail, at) = row?;
                Ok(Decision {
                    fragment: fragment.map(index_of).transpose()?,
                    kind: DecisionKind::parse(&kind).ok_or_else(|| Failure(format!("a decision of kind {kind:?}")))?,
                    detail,
                    at,
                })
            })
            .collect::<Result<Vec<_>, Failure>>()?
        };
        Ok(SessionState {
            summary,
            calibration,
            fragments,
            poses,
            placements,
            decisions,
        })
    }

    /// Writes `session`'s placements (`placements.json`, `placements.csv`), the calibration
    /// it used (`calibration.json`, where it has one) and, given its template (BGR), the
    /// assembled image (`assembly.png`: every placed fragment's cut-out at its pose over the
    /// faded template) into `dir`; returns the files written.
    pub fn export(&self, session: SessionId, dir: &Path, template: Option<&Mat>) -> Result<Vec<PathBuf>, StoreError> {
        let state = self.load(session)?;
        let write_fail = |path: &Path, e: std::io::Error| self.fail(format!("cannot write {}: {e}", path.display()));
        std::fs::create_dir_all(dir).map_err(|e| write_fail(dir, e))?;
        let mut written = Vec::new();
        let json = dir.join("placements.json");
        let body = serde_json::to_string_pretty(&state.placements).map_err(|e| self.fail(e))?;
        std::fs::write(&json, body).map_err(|e| write_fail(&json, e))?;
        written.push(json);
        let csv = dir.join("placements.csv");
        std::fs::write(&csv, placements_csv(&state.placements)).map_err(|e| write_fail(&csv, e))?;
        written.push(csv);
        if let Some(calibration) = &state.calibration {
            let path = dir.join("calibration.json");
            calibration.save(&path).map_err(|e| self.fail(e))?;
            written.push(path);
        }
        if let Some(template) = template {
            let path = dir.join("assembly.png");
            let image = virtual_assembly(template, &self.placed_cutouts(session, &state)?).map_err(|e| self.fail(e))?;
            let saved = imgcodecs::imwrite(&path, &image, &Vector::new());
            if !saved.map_err(|e| self.fail(e))? {
                return Err(self.fail(format!("cannot write {}", path.display())));
            }
            written.push(path);
        }
        Ok(written)
    }

    /// The cut-outs of the placed fragments with their template poses; a placed fragment
    /// without a kept cut-out or a pose is left out of the picture.
    fn placed_cutouts(&self, session: SessionId, state: &SessionState) -> Result<Vec<(Mat, Similarity2)>, StoreError> {
        let mut pieces = Vec::new();
        for fragment in state.placed() {
            let (Some(record), Some(pose)) = (
                state.fragments.iter().find(|f| f.index == fragment),
                state.poses.get(&fragment),
            ) else {
                continue;
            };
            if let Some(cutout) = self.cutout(session, fragment)? {
                pieces.push((cutout, pose.template_t_frame.then_after(&record.frame_t_cutout())));
            }
        }
        Ok(pieces)
    }

    /// A fragment's kept cut-out (BGRA), if one was kept.
    pub fn cutout(&self, session: SessionId, fragment: usize) -> Result<Option<Mat>, StoreError> {
        let index = index_value(fragment).map_err(|f| self.fail(f.0))?;
        let png: Option<Vec<u8>> = self
            .connection
            .query_row(
                "SELECT cutout_png FROM fragments WHERE session = ?1 AND fragment = ?2",
                params![session, index],
                |row| row.get(0),
            )
            .optional()
            .map_err(|e| self.fail(format!("reading fragment {fragment}'s cut-out: {e}")))?
            .flatten();
        let Some(png) = png else {
            return Ok(None);
        };
        let cutout = imgcodecs::imdecode(&Vector::<u8>::from_slice(&png), imgcodecs::IMREAD_UNCHANGED)
            .map_err(|e| self.fail(format!("fragment {fragment}'s cut-out: {e}")))?;
        if cutout.channels() != 4 {
            return Err(self.fail(format!("fragment {fragment}'s cut-out is not a BGRA picture")));
        }
        Ok(Some(cutout))
    }
}

/// The session's placement under way, if one is.
fn placement_under_way(tx: &Transaction, session: SessionId) -> Result<Option<PlacementId>, Failure> {
    Ok(tx
        .query_row(
            "SELECT id FROM placements WHERE session = ?1 AND status = 'in_progress'",
            [session],
            |row| row.get(0),
        )
        .optional()?)
}

/// A failure inside a transaction, in words.
struct Failure(String);

impl From<rusqlite::Error> for Failure {
    fn from(error: rusqlite::Error) -> Self {
        Self(error.to_string())
    }
}

type SummaryRow = (i64, String, String, String, Option<String>);

fn summary_of((id, created_at, templates, mode, finished_at): SummaryRow) -> Result<SessionSummary, Failure> {
    Ok(SessionSummary {
        id,
        created_at,
        templates: from_json(&templates)?,
        mode: SessionMode::parse(&mode).ok_or_else(|| Failure(format!("session {id} has mode {mode:?}")))?,
        finished_at,
    })
}

/// Refuses a session that does not exist or is finished.
fn open_session(tx: &Transaction, session: SessionId) -> Result<(), Failure> {
    let finished: Option<Option<String>> = tx
        .query_row("SELECT finished_at FROM sessions WHERE id = ?1", [session], |row| {
            row.get(0)
        })
        .optional()?;
    match finished {
        None => Err(Failure(format!("there is no session {session}"))),
        Some(Some(at)) => Err(Failure(format!("session {session} was finished at {at}"))),
        Some(None) => Ok(()),
    }
}

fn placement_record(tx: &Transaction, placement: PlacementId) -> Result<String, Failure> {
    tx.query_row("SELECT record FROM placements WHERE id = ?1", [placement], |row| {
        row.get(0)
    })
    .optional()?
    .ok_or_else(|| Failure(format!("there is no placement {placement}")))
}

/// Moves a placement from `from` to `to`; refused (naming where it stands) when it is not at
/// `from`, so that a stopped placement is never taken for a finished one.
fn move_placement(
    tx: &Transaction,
    placement: PlacementId,
    from: PlacementStatus,
    to: PlacementStatus,
    note: Option<&str>,
) -> Result<(), Failure> {
    let moved = tx.execute(
        "UPDATE placements SET status = ?3, note = coalesce(?4, note),
             ended_at = coalesce(ended_at, strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
         WHERE id = ?1 AND status = ?2",
        params![placement, from.as_str(), to.as_str(), note],
    )?;
    if moved == 1 {
        return Ok(());
    }
    let status: Option<String> = tx
        .query_row("SELECT status FROM placements WHERE id = ?1", [placement], |row| {
            row.get(0)
        })
        .optional()?;
    Err(Failure(match status {
        None => format!("there is no placement {placement}"),
        Some(status) => format!("placement {placement} is {status}, not {}", from.as_str()),
    }))
}

fn insert_decision(
    tx: &Transaction,
    session: SessionId,
    fragment: Option<i64>,
    kind: DecisionKind,
    detail: &str,
) -> Result<(), Failure> {
    tx.execute(
        "INSERT INTO decisions (session, fragment, kind, detail) VALUES (?1, ?2, ?3, ?4)",
        params![session, fragment, kind.as_str(), detail],
    )?;
    Ok(())
}

fn index_value(index: usize) -> Result<i64, Failure> {
    i64::try_from(index).map_err(|_| Failure(format!("fragment index {index} is too large")))
}

fn index_of(value: i64) -> Result<usize, Failure> {
    usize::try_from(value).map_err(|_| Failure(format!("fragment index {value} is negative")))
}

fn to_json<T: Serialize + ?Sized>(value: &T) -> Result<String, Failure> {
    let json = serde_json::to_string(value).map_err(|e| Failure(format!("a record cannot be written as JSON: {e}")))?;
    if json.len() > MAX_RECORD_BYTES {
        return Err(Failure(format!(
            "a record of {} bytes is over the {MAX_RECORD_BYTES}-byte limit",
            json.len()
        )));
    }
    Ok(json)
}

fn from_json<T: for<'de> Deserialize<'de>>(json: &str) -> Result<T, Failure> {
    serde_json::from_str(json).map_err(|e| Failure(format!("a stored record does not read back: {e}")))
}

/// The placements as CSV: one row each, angles in degrees, the note quoted.
fn placements_csv(placements: &[StoredPlacement]) -> String {
    let mut csv = String::from(
        "placement,fragment,status,placed_by,target_x_m,target_y_m,target_yaw_deg,error_mm,error_deg,started_at,ended_at,note\n",
    );
    for p in placements {
        let status = serde_json::to_value(p.status)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default();
        let placed_by = match p.record.placed_by {
            PlacedBy::Robot => "robot",
            PlacedBy::Hand => "hand",
        };
        let (error_mm, error_deg) = p.record.error.map_or((String::new(), String::new()), |e| {
            (format!("{:.3}", e.distance_mm), format!("{:.3}", e.angle_deg))
        });
        let note = p.note.as_deref().unwrap_or("").replace('"', "\"\"");
        csv.push_str(&format!(
            "{},{},{status},{placed_by},{:.6},{:.6},{:.3},{error_mm},{error_deg},{},{},\"{note}\"\n",
            p.id,
            p.record.fragment,
            p.record.target.centre_m[0],
            p.record.target.centre_m[1],
            p.record.target.yaw_rad.to_degrees(),
            p.started_at,
            p.ended_at.as_deref().unwrap_or(""),
        ));
    }
    csv
}
