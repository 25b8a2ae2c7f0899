//! The console killed with SIGKILL 20 times at random moments of an automatic session in
//! tmux against `folio-workcell`: after every kill the store passes SQLite's integrity
//! check and holds everything it held just before, and the console started again resumes
//! the same session, reporting the placement it left under way.

#[allow(dead_code)]
mod common;

use common::tmux_cell::{start_cell, Console};
use folio::session::store::{PlacementStatus, SessionState, StoredPlacement};
use folio_workcell::remote_cell::RemoteCell;
use rand::{Rng, SeedableRng};
use std::time::Duration;

const KILLS: usize = 20;

fn integrity(console: &Console) -> String {
    let connection = rusqlite::Connection::open(console.workspace.join("folio.db")).unwrap();
    connection
        .query_row("PRAGMA integrity_check", [], |row| row.get(0))
        .unwrap()
}

/// Whether `after` still holds `before`'s placement as it was or further on.
fn kept(before: &StoredPlacement, after: &SessionState) -> bool {
    after.placements.iter().any(|p| {
        p.id == before.id
            && p.record.fragment == before.record.fragment
            && match before.status {
                PlacementStatus::InProgress => p.status != PlacementStatus::Undone,
                status => p.status == status,
            }
    })
}

#[test]
fn twenty_kills_of_an_automatic_session_lose_nothing_committed() {
    let dir = tempfile::tempdir().unwrap();
    let cell = start_cell(dir.path(), 10, 11);
    let mut console = Console::configure(dir.path(), &cell, "automatic");
    console.start();
    console.wait_log("session 1 open", Duration::from_secs(60));
    console.wait_idle();
    console.keys(&["c", "y"]);
    console.wait_log("calibration: calibrated from", Duration::from_secs(240));
    RemoteCell::new(cell.cell).lay_out().unwrap();
    console.wait_idle();
    console.keys(&["d"]);
    console.wait_log("detection: ", Duration::from_secs(240));

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
    let mut interrupted_seen = 0;
    for kill in 0..KILLS {
        console.wait_idle();
        console.keys(&["a", "y"]);
        std::thread::sleep(Duration::from_millis(rng.gen_range(200..4000)));
        let before = console.session();
        console.kill9();
        assert_eq!(integrity(&console), "ok", "after kill {}", kill + 1);
        let after = console.session();
        assert_eq!(after.summary.id, before.summary.id);
        assert!(after.fragments.len() >= before.fragments.len());
        for placement in &before.placements {
            assert!(
                kept(placement, &after),
                "kill {}: placement {} lost",
                kill + 1,
                placement.id
            );
        }
        let under_way = after
            .placements
            .iter()
            .filter(|p| p.status == PlacementStatus::InProgress)
            .count();
        assert!(under_way <= 1, "kill {}: {under_way} placements under way", kill + 1);

        console.start();
        console.wait_log("session 1 open", Duration::from_secs(60));
        if under_way == 1 {
            console.wait_log("placement was interrupted", Duration::from_secs(30));
            interrupted_seen += 1;
        }
        let resumed = console.session();
        assert!(resumed
            .placements
            .iter()
            .all(|p| p.status != PlacementStatus::InProgress));
        assert_eq!(
            resumed.placed(),
            after.placed(),
            "kill {}: the resume keeps what was placed",
            kill + 1
        );
    }
    assert!(interrupted_seen > 0, "no kill landed in a placement");
    let state = console.session();
    assert!(
        !state.placed().is_empty(),
        "the session made progress between the kills"
    );
}
