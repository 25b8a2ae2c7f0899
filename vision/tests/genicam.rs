//! The GenICam source against aravis's own fake GigE Vision camera (`arv-fake-gv-camera-0.8`
//! from Debian's `aravis-tools`, installed by scripts/setup.sh) on loopback: one test, since
//! the fake camera takes the GigE Vision control port.

use folio_vision::frame_source::{discover_genicam, FrameSource, GenicamCamera, GenicamDevice};
use opencv::core::{self, Mat};
use opencv::prelude::*;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const FAKE_CAMERA: &str = "arv-fake-gv-camera-0.8";

/// The fake camera's process, killed when the test ends however it ends.
struct FakeCamera(Child);

impl Drop for FakeCamera {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_fake_camera(serial: &str) -> FakeCamera {
    let child = Command::new(FAKE_CAMERA)
        .args(["-i", "127.0.0.1", "-s", serial])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("{FAKE_CAMERA} (Debian aravis-tools; run scripts/setup.sh): {e}"));
    FakeCamera(child)
}

fn discover_within(serial: &str, limit: Duration) -> GenicamDevice {
    let start = Instant::now();
    loop {
        let devices = discover_genicam().unwrap();
        if let Some(device) = devices.into_iter().find(|d| d.id.contains(serial)) {
            return device;
        }
        assert!(start.elapsed() < limit, "the fake camera {serial} was not discovered");
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn mean_gray(frame: &Mat) -> f64 {
    core::mean(frame, &core::no_array()).unwrap()[1]
}

#[test]
fn a_fake_gige_camera_is_found_set_streamed_and_reported_lost_when_killed() {
    let serial = format!("FOLIO{}", std::process::id());
    let mut fake = start_fake_camera(&serial);
    let device = discover_within(&serial, Duration::from_secs(15));
    assert_eq!(device.protocol, "GigEVision");
    assert_eq!(device.vendor, "Aravis");
    assert!(device.address.contains("127.0.0.1"), "{device:?}");

    let mut camera = GenicamCamera::open(&device.id).unwrap();
    assert!(camera.describe().contains(&serial));
    let exposure = camera.set_exposure_us(10000.0).unwrap();
    assert!((exposure - 10000.0).abs() < 1.0, "exposure read back {exposure}");
    assert!((camera.exposure_us().unwrap() - exposure).abs() < 1e-9);
    let gain = camera.set_gain_db(1.0).unwrap();
    assert!((gain - 1.0).abs() < 0.01, "gain read back {gain}");
    assert!((camera.gain_db().unwrap() - gain).abs() < 1e-9);
    let refused = camera.set_exposure_us(-5.0).unwrap_err().to_string();
    assert!(
        refused.contains("outside its range") && refused.contains(&serial),
        "{refused}"
    );
    assert!(
        (camera.exposure_us().unwrap() - exposure).abs() < 1e-9,
        "a refused value changes nothing"
    );

    let mut means = Vec::new();
    let mut first: Option<Mat> = None;
    let mut changed = 0;
    for _ in 0..100 {
        let frame = camera.grab().unwrap().expect("a camera always has a next frame");
        assert_eq!((frame.cols(), frame.rows(), frame.channels()), (512, 512, 3));
        assert_eq!(frame.depth(), core::CV_8U);
        means.push(mean_gray(&frame));
        if let Some(first) = &first {
            let mut difference = Mat::default();
            core::absdiff(first, &frame, &mut difference).unwrap();
            if core::norm(&difference, core::NORM_L1, &core::no_array()).unwrap() > 0.0 {
                changed += 1;
            }
        } else {
            first = Some(frame);
        }
    }
    assert!(
        changed > 90,
        "the fake camera's pattern moves: {changed} of 99 frames differ from the first"
    );

    // Its pattern scales with exposure, so a shorter exposure must show as darker frames.
    let bright = means.iter().sum::<f64>() / means.len() as f64;
    camera.set_exposure_us(1000.0).unwrap();
    let dim: f64 = (0..10)
        .map(|_| mean_gray(&camera.grab().unwrap().unwrap()))
        .sum::<f64>()
        / 10.0;
    assert!(
        bright > dim * 1.2,
        "exposure 10 ms gives mean {bright:.1}, 1 ms {dim:.1}"
    );

    camera.set_frame_timeout(Duration::from_secs(1));
    fake.0.kill().unwrap();
    fake.0.wait().unwrap();
    let killed = Instant::now();
    let error = loop {
        match camera.grab() {
            // Frames already in flight may still arrive.
            Ok(Some(_)) => assert!(killed.elapsed() < Duration::from_secs(5), "frames after the kill"),
            Ok(None) => panic!("a lost camera is an error, not an end"),
            Err(error) => break error.to_string(),
        }
    };
    assert!(error.contains("lost") && error.contains(&serial), "{error}");
    assert!(
        killed.elapsed() < Duration::from_secs(10),
        "the loss took {:?}",
        killed.elapsed()
    );
    let again = camera.grab().unwrap_err().to_string();
    assert!(again.contains("lost"), "it stays lost: {again}");
    drop(camera);
}
