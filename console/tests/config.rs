//! The console's configuration: layered files, errors that name the key and the file, and
//! the frame source a configuration opens.

use folio::config::{CameraConfig, ConsoleConfig};
use folio::session::store::SessionMode;
use std::path::PathBuf;

fn write(dir: &std::path::Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn later_files_override_key_by_key_and_a_later_camera_replaces_the_earlier_whole() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.toml");
    assert_eq!(
        ConsoleConfig::load_layered(std::slice::from_ref(&missing)).unwrap(),
        ConsoleConfig::default()
    );
    let user = write(
        dir.path(),
        "config.toml",
        "[camera]\nsource = \"genicam\"\nid = \"Basler-4711\"\nexposure_us = 8000\n\n[robot]\nhost = \"192.168.0.12\"\nmax_speed_m_s = 0.1\n",
    );
    let session = write(
        dir.path(),
        "session.toml",
        "[camera]\nsource = \"folder\"\npath = \"frames\"\n\n[robot]\nrtde_port = 30014\n\n[session]\nmode = \"automatic\"\n",
    );
    let config = ConsoleConfig::load_layered(&[user.clone(), missing, session]).unwrap();
    assert_eq!(config.camera, CameraConfig::Folder { path: "frames".into() });
    assert_eq!(config.robot.host.to_string(), "192.168.0.12");
    assert_eq!(config.robot.rtde_port, 30014);
    assert_eq!(config.robot.dashboard_port, 29999);
    assert_eq!(config.robot.motion_limits().max_speed, 0.1);
    assert_eq!(config.session.mode, SessionMode::Automatic);
    let alone = ConsoleConfig::load_layered(&[user]).unwrap();
    assert!(
        matches!(alone.camera, CameraConfig::Genicam { ref id, exposure_us: Some(e), .. } if id == "Basler-4711" && e == 8000.0)
    );
}

#[test]
fn a_bad_key_or_value_is_named_with_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let good = write(dir.path(), "config.toml", "[robot]\nmax_speed_m_s = 0.2\n");
    for (text, says) in [
        ("[robot]\nmax_sped_m_s = 0.1\n", "max_sped_m_s"),
        (
            "[robot]\nmax_speed_m_s = 2.0\n",
            "robot.max_speed_m_s must be above 0 and at most 0.25",
        ),
        ("[robot]\nrtde_port = 0\n", "robot.rtde_port"),
        ("[camera]\nsource = \"webcam\"\n", "webcam"),
        (
            "[camera]\nsource = \"genicam\"\nid = \"x\"\nframe_timeout_s = 0\n",
            "camera.frame_timeout_s",
        ),
        ("[camera]\nsource = \"folder\"\n", "path"),
        ("[session]\nmode = \"sometimes\"\n", "sometimes"),
        ("[session]\ntemplates = []\n", "session.templates"),
        ("[robot\n", "session.toml"),
    ] {
        let bad = write(dir.path(), "session.toml", text);
        let error = ConsoleConfig::load_layered(&[good.clone(), bad]).unwrap_err();
        assert!(
            error.contains("session.toml") && error.contains(says),
            "{text:?}: {error}"
        );
    }
}

#[test]
fn the_configured_camera_opens_as_a_frame_source() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let image =
        opencv::core::Mat::new_rows_cols_with_default(12, 16, opencv::core::CV_8UC3, opencv::core::Scalar::all(90.0))
            .unwrap();
    assert!(opencv::imgcodecs::imwrite(
        frames.join("0001.png").to_str().unwrap(),
        &image,
        &opencv::core::Vector::new()
    )
    .unwrap());
    let mut folder = CameraConfig::Folder { path: frames.clone() }.open().unwrap();
    assert!(folder.grab().unwrap().is_some());
    assert!(folder.grab().unwrap().is_none());
    let cell = CameraConfig::default().open().unwrap();
    assert!(cell.describe().contains("127.0.0.1:30100"), "{}", cell.describe());
    let missing = CameraConfig::Folder {
        path: dir.path().join("nowhere"),
    }
    .open()
    .err()
    .unwrap()
    .to_string();
    assert!(missing.contains("nowhere"), "{missing}");
}

#[test]
fn a_configuration_over_a_mebibyte_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.toml");
    let padding = "# padding\n".repeat(folio::config::MAX_CONFIG_BYTES / 10 + 1);
    std::fs::write(&path, format!("[session]\nmode = \"manual\"\n{padding}")).unwrap();
    let refused = folio::config::ConsoleConfig::load_layered(&[path]).unwrap_err();
    assert!(
        refused.contains("huge.toml") && refused.contains("at most 1048576 bytes"),
        "{refused}"
    );
}

#[test]
fn a_cell_design_file_is_read_and_a_bad_one_named() {
    let dir = tempfile::tempdir().unwrap();
    let layout = folio_workcell::layout::CellLayout::standard().unwrap();
    let design = folio_workcell::calibrate::CellDesign::of(&layout);
    let file = write(dir.path(), "design.json", &serde_json::to_string(&design).unwrap());
    let config = write(dir.path(), "session.toml", &format!("[cell]\ndesign = {file:?}\n"));
    let loaded = folio::config::ConsoleConfig::load_layered(&[config]).unwrap();
    assert_eq!(loaded.cell.load().unwrap(), Some(design));

    let broken = write(dir.path(), "broken.json", "{\"frame_board\": 3}");
    let config = write(dir.path(), "broken.toml", &format!("[cell]\ndesign = {broken:?}\n"));
    let refused = folio::config::ConsoleConfig::load_layered(&[config]).unwrap_err();
    assert!(
        refused.contains("broken.toml: cell.design: ") && refused.contains("broken.json: not a cell design"),
        "checked at start, naming both files: {refused}"
    );
    let gone = dir.path().join("gone.json");
    let config = write(dir.path(), "gone.toml", &format!("[cell]\ndesign = {gone:?}\n"));
    let refused = folio::config::ConsoleConfig::load_layered(&[config]).unwrap_err();
    assert!(refused.contains("gone.json: no such file"), "{refused}");
}
