//! The workcell's projector: the real `folio-projector`, run headless on an overlay socket,
//! writing each frame it draws to a PNG that the simulated camera reads as the light it
//! casts. Consoles send it scenes exactly as they would to the projector over a real table.

use crate::WorkcellError;
use opencv::core::Mat;
use opencv::imgcodecs;
use opencv::prelude::*;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How long the projector may take to open its socket and draw its first frame (lavapipe
/// compiles its shaders at start).
const START_TIMEOUT: Duration = Duration::from_secs(60);

/// The variable that names the projector binary, when it is not beside this one.
pub const PROJECTOR_BIN_VAR: &str = "FOLIO_PROJECTOR_BIN";

/// A running headless projector; dropping it stops the process, and so does the end of the
/// thread that started it (the kernel's parent-death signal), however that ends.
pub struct HeadlessProjector {
    child: Child,
    socket: PathBuf,
    frame: PathBuf,
}

/// The `folio-projector` binary: [`PROJECTOR_BIN_VAR`], or the one built beside the running
/// executable (a test's executable lies one folder further down).
pub fn projector_binary() -> Result<PathBuf, WorkcellError> {
    if let Some(path) = std::env::var_os(PROJECTOR_BIN_VAR) {
        return Ok(PathBuf::from(path));
    }
    let exe =
        std::env::current_exe().map_err(|e| WorkcellError::Projector(format!("cannot find this program: {e}")))?;
    exe.ancestors()
        .skip(1)
        .take(2)
        .map(|dir| dir.join("folio-projector"))
        .find(|candidate| candidate.is_file())
        .ok_or_else(|| {
            WorkcellError::Projector(format!(
                "folio-projector is not beside {}; build it (cargo build -p folio-projector) or set {PROJECTOR_BIN_VAR}",
                exe.display()
            ))
        })
}

impl HeadlessProjector {
    /// Starts `binary` headless at `size`, its socket and frame in `dir`, and waits for its
    /// first frame.
    pub fn start(binary: &Path, dir: &Path, size: [u32; 2]) -> Result<Self, WorkcellError> {
        Self::start_at(
            binary,
            &dir.join("projector.sock"),
            &dir.join("projector-frame.png"),
            size,
        )
    }

    /// Starts `binary` headless at `size` on the overlay socket `socket`, writing its frames
    /// to `frame`, and waits for its first frame.
    pub fn start_at(binary: &Path, socket: &Path, frame: &Path, size: [u32; 2]) -> Result<Self, WorkcellError> {
        let (socket, frame) = (socket.to_owned(), frame.to_owned());
        let _ = std::fs::remove_file(&frame);
        let mut command = Command::new(binary);
        // SAFETY: the closure runs in the child between fork and exec and calls only
        // prctl, which is async-signal-safe. It asks the kernel to end the projector with its
        // parent, so that a workcell killed outright leaves no projector behind.
        unsafe {
            command.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) == 0 {
                    Ok(())
                } else {
                    Err(std::io::Error::last_os_error())
                }
            });
        }
        let child = command
            .arg("--headless")
            .arg("--socket")
            .arg(&socket)
            .arg("--out")
            .arg(&frame)
            .args(["--width", &size[0].to_string(), "--height", &size[1].to_string()])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .map_err(|e| WorkcellError::Projector(format!("cannot start {}: {e}", binary.display())))?;
        let mut projector = Self { child, socket, frame };
        let started = Instant::now();
        while !(projector.frame.is_file() && projector.socket.exists()) {
            if let Ok(Some(status)) = projector.child.try_wait() {
                return Err(WorkcellError::Projector(format!(
                    "{} exited ({status}) before drawing a frame",
                    binary.display()
                )));
            }
            if started.elapsed() > START_TIMEOUT {
                return Err(WorkcellError::Projector(format!(
                    "{} drew no frame within {} s",
                    binary.display(),
                    START_TIMEOUT.as_secs()
                )));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        Ok(projector)
    }

    /// The overlay socket to send scenes to.
    pub fn socket(&self) -> &Path {
        &self.socket
    }

    /// The last frame drawn, BGRA; an error when the projector has died or the frame cannot
    /// be read.
    pub fn frame(&mut self) -> Result<Mat, WorkcellError> {
        if let Ok(Some(status)) = self.child.try_wait() {
            return Err(WorkcellError::Projector(format!("the projector has exited ({status})")));
        }
        read_frame(&self.frame)
    }

    /// The file each frame replaces.
    pub fn frame_file(&self) -> &Path {
        &self.frame
    }
}

/// The projector frame in `path`, BGRA; an error names the file.
pub fn read_frame(path: &Path) -> Result<Mat, WorkcellError> {
    let image = imgcodecs::imread(path, imgcodecs::IMREAD_UNCHANGED)?;
    if image.empty() || image.channels() != 4 {
        return Err(WorkcellError::Projector(format!(
            "{} is not an RGBA frame",
            path.display()
        )));
    }
    Ok(image)
}

impl Drop for HeadlessProjector {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
