//! The session store killed at random moments: a child process (this test binary, running
//! its ignored writer test) places fragments and says each change once it is committed; it
//! is killed with SIGKILL 20 times. After each kill the store must open intact, hold every
//! change the child said, report at most the one placement left under way as interrupted,
//! and let the session go on.

use folio::session::store::{PlacementStatus, SessionMode, SessionStore};
use folio_core::placement::{PlacedBy, PlacementError, PlacementRecord, TableTarget};
use folio_core::Similarity2;
use rand::{Rng, SeedableRng};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

const CHILD_VAR: &str = "FOLIO_STORE_DURABILITY_CHILD";
const CHILD_TEST: &str = "durability_child_places_fragments_until_killed";

fn placement(fragment: usize) -> PlacementRecord {
    PlacementRecord {
        fragment,
        template_t_frame: Similarity2::new(2.0, 0.1, fragment as f64, 3.0),
        target: TableTarget {
            centre_m: [0.4, 0.1],
            yaw_rad: 0.1,
        },
        placed_by: PlacedBy::Robot,
        error: None,
    }
}

#[test]
#[ignore = "the durability test runs it as its child process"]
fn durability_child_places_fragments_until_killed() {
    let path = std::env::var(CHILD_VAR).expect("run by the durability test, which names the store");
    let mut store = SessionStore::open(Path::new(&path)).unwrap();
    let session = match store.latest_open().unwrap() {
        Some(session) => {
            store.resume(session).unwrap();
            session
        }
        None => store
            .create_session(&["page.png".into()], SessionMode::Automatic, None)
            .unwrap(),
    };
    let mut fragment = store.load(session).unwrap().placements.len() + 1;
    let mut out = std::io::stdout().lock();
    loop {
        let id = store.begin_placement(session, &placement(fragment)).unwrap();
        writeln!(out, "began {id}").unwrap();
        out.flush().unwrap();
        let error = PlacementError {
            distance_mm: 0.1,
            angle_deg: 0.2,
        };
        store.finish_placement(id, Some(error)).unwrap();
        writeln!(out, "placed {id}").unwrap();
        out.flush().unwrap();
        fragment += 1;
    }
}

#[test]
fn twenty_kills_at_random_moments_lose_nothing_committed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("folio.db");
    let mut rng = rand::rngs::StdRng::seed_from_u64(20);
    let mut said_placed = Vec::new();
    let mut said_began = Vec::new();
    for round in 0..20 {
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args(["--exact", CHILD_TEST, "--ignored", "--nocapture", "--test-threads=1"])
            .env(CHILD_VAR, &path)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let reader = std::thread::spawn(move || {
            BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
                .collect::<Vec<String>>()
        });
        std::thread::sleep(Duration::from_millis(rng.gen_range(60..400)));
        child.kill().unwrap();
        child.wait().unwrap();
        for line in reader.join().unwrap() {
            let mut words = line.split_whitespace();
            match (words.next(), words.next().and_then(|id| id.parse::<i64>().ok())) {
                (Some("began"), Some(id)) => said_began.push(id),
                (Some("placed"), Some(id)) => said_placed.push(id),
                _ => {}
            }
        }

        let connection = rusqlite::Connection::open(&path).unwrap();
        let check: String = connection
            .query_row("PRAGMA integrity_check", [], |row| row.get(0))
            .unwrap();
        assert_eq!(check, "ok", "round {round}");
        drop(connection);
        let mut store = SessionStore::open(&path).unwrap();
        let Some(session) = store.latest_open().unwrap() else {
            assert!(said_began.is_empty(), "round {round}: changes said but no session");
            continue;
        };
        let (state, interrupted) = store.resume(session).unwrap();
        assert!(interrupted.len() <= 1, "round {round}: {interrupted:?}");
        let status_of = |id: i64| state.placements.iter().find(|p| p.id == id).map(|p| p.status);
        for &id in &said_placed {
            assert_eq!(
                status_of(id),
                Some(PlacementStatus::Placed),
                "round {round}: placement {id} said placed"
            );
        }
        for &id in &said_began {
            assert!(
                status_of(id).is_some(),
                "round {round}: placement {id} said begun is gone"
            );
        }
        assert!(
            state.placements.iter().all(|p| p.status != PlacementStatus::InProgress),
            "round {round}: nothing stays under way after a resume"
        );
    }
    assert!(
        said_placed.len() >= 20,
        "the child got work done: {} placements",
        said_placed.len()
    );
}
