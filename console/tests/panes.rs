//! The console's panes and overlays drawn on ratatui's TestBackend, at 80×24 (the smallest
//! terminal the console supports) and at 160×48, compared with their snapshots; and what the
//! keys do to the console's state. The pictures are cut from a bundled reference page.

use folio::session::engine::Command;
use folio::session::picture::picture_of;
use folio::session::store::SessionMode;
use folio::session::view::{
    CalibrationView, CameraView, FragmentStatus, FragmentView, Link, Picture, ProjectorView, RobotView, SessionView,
};
use folio::tui::app::{App, Effect, Overlay};
use folio::tui::images::Images;
use folio::tui::panes::draw;
use folio_core::job::ProgressEvent;
use folio_core::placement::PlacementError;
use opencv::core::{Mat, Rect};
use opencv::prelude::*;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use ratatui::Terminal;

const PAGE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../data/references/handwritten/letter-1882.jpg"
);

fn page() -> Mat {
    folio_vision::images::read_bgr(std::path::Path::new(PAGE)).unwrap()
}

fn crop(x: i32, y: i32, w: i32, h: i32, longest: i32) -> Picture {
    let page = page();
    let region = Mat::roi(&page, Rect::new(x, y, w, h)).unwrap().try_clone().unwrap();
    picture_of(&region, longest).unwrap()
}

fn fragment(index: usize, status: FragmentStatus) -> FragmentView {
    let located = status != FragmentStatus::NotLocated;
    FragmentView {
        index,
        status,
        area_px: 14_000 + index as u64 * 731,
        pose: located.then_some((37.5 * index as f64 - 60.0, 1.98)),
        target: located.then_some((
            [430.0 + 21.5 * index as f64, 180.0 - 9.25 * index as f64],
            12.5 * index as f64,
        )),
        verification: located.then_some(0.9 - 0.07 * index as f64),
        method: if located {
            "cascade-aliked".into()
        } else {
            String::new()
        },
        error: (status == FragmentStatus::Placed).then_some(PlacementError {
            distance_mm: 0.42,
            angle_deg: -0.31,
        }),
        placed_by: (status == FragmentStatus::Placed).then(|| "robot".to_string()),
        note: (status == FragmentStatus::Interrupted).then(|| "stopped: the operator stopped the robot".to_string()),
        cutout: located.then(|| crop(100 + 40 * index as i32, 200, 180, 140, 96)),
        target_region: located.then(|| crop(120 + 40 * index as i32, 210, 200, 160, 96)),
    }
}

fn view() -> SessionView {
    SessionView {
        session: Some(3),
        templates: vec![PAGE.into(), "form.png".into()],
        active_template: 0,
        mode: SessionMode::Manual,
        fragments: vec![
            fragment(1, FragmentStatus::Placed),
            fragment(2, FragmentStatus::Located),
            fragment(3, FragmentStatus::Interrupted),
            fragment(4, FragmentStatus::NotLocated),
            fragment(5, FragmentStatus::Skipped),
        ],
        table: Some(picture_of(&page(), 320).unwrap()),
        robot: RobotView {
            address: "127.0.0.1".into(),
            link: Link::Up,
            activity: "idle".into(),
            tcp: Some([0.2061, 0.0772, 0.1074, 3.1, 0.0, 0.0]),
            air: Some(false),
            limits: (0.25, 1.2),
        },
        projector: ProjectorView {
            socket: "/run/user/1000/folio-projector.sock".into(),
            link: Link::Up,
            scene: "the target of fragment 2".into(),
        },
        camera: CameraView {
            source: "the workcell's camera at 127.0.0.1:30100".into(),
            link: Link::Up,
        },
        calibration: CalibrationView {
            parts: vec![
                ("camera".into(), true),
                ("table".into(), true),
                ("projector".into(), true),
                ("robot".into(), true),
            ],
            age: Some("3 min old".into()),
            residuals: vec![
                ("camera RMS".into(), "0.053 px".into()),
                ("hand-eye RMS".into(), "0.021 mm, 0.004 deg".into()),
                ("projector RMS".into(), "0.142 px".into()),
            ],
            valid: true,
        },
    }
}

fn app_with(view: SessionView) -> App {
    let mut app = App::new();
    app.show(view);
    app.logged(" INFO session 3 open");
    app.logged(" INFO detection: 5 fragments found, 4 located");
    app.logged(" INFO robot placing fragment 1: fragment 1 placed by the robot: 0.42 mm, -0.31 deg off");
    app
}

fn screen(app: &App, width: u16, height: u16) -> TestBackend {
    let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
    let mut images = Images::halfblocks();
    terminal.draw(|frame| draw(frame, app, &mut images)).unwrap();
    terminal.backend().clone()
}

fn key(code: KeyCode) -> KeyEvent {
    KeyEvent::new(code, KeyModifiers::NONE)
}

#[test]
fn every_pane_at_80_by_24() {
    let mut app = app_with(view());
    app.on_key(key(KeyCode::Down));
    insta::assert_snapshot!("session_80x24", screen(&app, 80, 24));
}

#[test]
fn every_pane_at_160_by_48() {
    let mut app = app_with(view());
    app.on_key(key(KeyCode::Down));
    insta::assert_snapshot!("session_160x48", screen(&app, 160, 48));
}

#[test]
fn help_overlay_at_both_sizes() {
    let mut app = app_with(view());
    app.on_key(key(KeyCode::Char('?')));
    assert_eq!(app.overlay, Some(Overlay::Help));
    insta::assert_snapshot!("help_80x24", screen(&app, 80, 24));
    insta::assert_snapshot!("help_160x48", screen(&app, 160, 48));
}

#[test]
fn a_job_and_lost_devices_as_shown() {
    let mut session = view();
    session.robot.link = Link::Down("connection refused (os error 111)".into());
    session.robot.air = Some(true);
    session.robot.activity = "placing fragment 3".into();
    session.projector.link = Link::Down("the projector at /tmp/p.sock: connection refused".into());
    session.camera.link = Link::Down("the camera stopped sending".into());
    session.calibration = CalibrationView::default();
    let mut app = app_with(session);
    app.began("robot placing fragment 3".into());
    app.progress(ProgressEvent {
        job: "robot placing fragment 3".into(),
        done: 2,
        total: 5,
        message: "holding the fragment".into(),
    });
    insta::assert_snapshot!("trouble_80x24", screen(&app, 80, 24));
    insta::assert_snapshot!("trouble_160x48", screen(&app, 160, 48));
}

#[test]
fn confirmation_before_automatic_placement() {
    let mut app = app_with(view());
    assert_eq!(app.on_key(key(KeyCode::Char('a'))), Effect::None);
    assert_eq!(app.overlay, None, "manual mode places nothing automatically");
    assert!(app.log.back().unwrap().contains("m switches"));
    let mut automatic = view();
    automatic.mode = SessionMode::Automatic;
    app.show(automatic);
    assert_eq!(app.on_key(key(KeyCode::Char('a'))), Effect::None);
    insta::assert_snapshot!("confirm_80x24", screen(&app, 80, 24));
    assert_eq!(app.on_key(key(KeyCode::Char('y'))), Effect::Run(Command::PlaceAll));
    assert_eq!(app.overlay, None);
    // A no leaves everything as it was.
    app.on_key(key(KeyCode::Char('a')));
    assert_eq!(app.on_key(key(KeyCode::Char('n'))), Effect::None);
    assert_eq!(app.overlay, None);
}

#[test]
fn before_the_session_opens() {
    insta::assert_snapshot!("opening_80x24", screen(&App::new(), 80, 24));
}

#[test]
fn the_stop_key_works_over_every_overlay_and_job() {
    let mut app = app_with(view());
    app.began("automatic placement".into());
    assert_eq!(app.on_key(key(KeyCode::Char(' '))), Effect::Stop);
    app.on_key(key(KeyCode::Char('?')));
    assert_eq!(app.on_key(key(KeyCode::Char(' '))), Effect::Stop);
    assert_eq!(app.overlay, None, "the stop closes the help");
    app.ended();
    app.on_key(key(KeyCode::Char('c')));
    assert!(matches!(app.overlay, Some(Overlay::Confirm { .. })));
    assert_eq!(app.on_key(key(KeyCode::Char(' '))), Effect::Stop);
    assert_eq!(app.overlay, None, "the stop answers no to the question");
}

#[test]
fn keys_act_on_the_selected_fragment_and_wait_for_a_job() {
    let mut app = app_with(view());
    assert_eq!(app.on_key(key(KeyCode::Enter)), Effect::Run(Command::Guide(1)));
    app.on_key(key(KeyCode::Char('2')));
    assert_eq!(app.selected_index(), Some(2));
    assert_eq!(app.on_key(key(KeyCode::Char('r'))), Effect::Run(Command::RobotPlace(2)));
    assert_eq!(app.on_key(key(KeyCode::Char('h'))), Effect::Run(Command::HandPlaced(2)));
    app.on_key(key(KeyCode::Char('4')));
    assert_eq!(app.selected_index(), Some(4));
    assert_eq!(
        app.on_key(key(KeyCode::Char('r'))),
        Effect::None,
        "fragment 4 is not located"
    );
    app.began("detection".into());
    app.on_key(key(KeyCode::Up));
    assert_eq!(app.on_key(key(KeyCode::Char('r'))), Effect::None, "busy");
    assert!(app.log.back().unwrap().contains("busy with detection"));
    app.ended();
    assert_eq!(
        app.on_key(key(KeyCode::Char('m'))),
        Effect::Run(Command::SetMode(SessionMode::Automatic))
    );
    assert_eq!(app.on_key(key(KeyCode::Char('q'))), Effect::Quit);
}

#[test]
fn a_new_view_keeps_the_selection_on_its_fragment() {
    let mut app = app_with(view());
    app.on_key(key(KeyCode::Char('3')));
    let mut next = view();
    next.fragments.remove(0);
    app.show(next);
    assert_eq!(app.selected_index(), Some(3));
}
