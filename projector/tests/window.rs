//! The fullscreen window under a bare X server (Xvfb, no window manager): it covers the whole
//! screen and shows the scene, checked on a screenshot (`xwd`).

use std::os::unix::fs::PermissionsExt;
use std::process::Command;

/// A screenshot in X's XWD format, 24-bit TrueColor at 32 bits per pixel.
struct Screenshot {
    width: usize,
    height: usize,
    bytes_per_line: usize,
    lsb_first: bool,
    pixels: Vec<u8>,
}

impl Screenshot {
    fn parse(data: &[u8]) -> Self {
        let field = |k: usize| u32::from_be_bytes(data[4 * k..4 * k + 4].try_into().unwrap()) as usize;
        let (header_size, bits_per_pixel, colormap_entries) = (field(0), field(11), field(19));
        assert_eq!(bits_per_pixel, 32, "expected a 32-bit screenshot");
        let start = header_size + 12 * colormap_entries;
        Self {
            width: field(4),
            height: field(5),
            bytes_per_line: field(12),
            lsb_first: field(7) == 0,
            pixels: data[start..].to_vec(),
        }
    }

    /// (red, green, blue) at (x, y).
    fn rgb(&self, x: usize, y: usize) -> [u8; 3] {
        let at = y * self.bytes_per_line + 4 * x;
        let p = &self.pixels[at..at + 4];
        if self.lsb_first {
            [p[2], p[1], p[0]]
        } else {
            [p[1], p[2], p[3]]
        }
    }
}

#[test]
fn the_window_fills_the_screen_and_shows_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.json");
    std::fs::write(
        &scene,
        r#"{"items": [
            {"id": "green", "shape": {"kind": "polygon", "closed": true,
              "points": [[100, 100], [300, 100], [300, 200], [100, 200]]},
             "style": {"color": [0, 255, 0, 255], "line_width_px": 2, "fill": [0, 255, 0, 255]}},
            {"id": "corner", "shape": {"kind": "polygon", "closed": true,
              "points": [[700, 500], [799, 500], [799, 599], [700, 599]]},
             "style": {"color": [255, 0, 0, 255], "line_width_px": 1, "fill": [255, 0, 0, 255]}}
        ]}"#,
    )
    .unwrap();
    let runtime = dir.path().join("xdg");
    std::fs::create_dir(&runtime).unwrap();
    std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    let shot = dir.path().join("shot.xwd");
    let log = dir.path().join("projector.log");
    let script = format!(
        "{bin} --scene {scene} 2> {log} & pid=$!; \
         for i in $(seq 100); do grep -q 'projector window' {log} && break; sleep 0.2; done; sleep 1.5; \
         xwd -root -silent > {shot}; kill $pid; wait $pid; true",
        bin = env!("CARGO_BIN_EXE_folio-projector"),
        scene = scene.display(),
        log = log.display(),
        shot = shot.display(),
    );
    let run = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 800x600x24", "sh", "-c", &script])
        .env("XDG_RUNTIME_DIR", &runtime)
        .output()
        .expect("xvfb-run (Debian package xvfb; scripts/setup.sh installs it)");
    let projector_log = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(
        run.status.success(),
        "{}\n{projector_log}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(projector_log.contains("projector window 800x600"), "{projector_log}");
    let screenshot = Screenshot::parse(&std::fs::read(&shot).unwrap());
    assert_eq!((screenshot.width, screenshot.height), (800, 600));
    assert_eq!(screenshot.rgb(200, 150), [0, 255, 0], "the filled polygon");
    assert_eq!(screenshot.rgb(50, 50), [0, 0, 0], "the black background");
    // The bottom-right corner of the screen is the window's: it covers the whole screen.
    assert_eq!(
        screenshot.rgb(795, 595),
        [255, 0, 0],
        "the window reaches the screen's corner"
    );
}
