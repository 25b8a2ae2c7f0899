//! The workcell's camera as a frame source (`folio_vision::frame_source`): each grab renders
//! the world as it is now, lit by the room's lamps and by whatever the projector last drew,
//! with fresh sensor noise. The pipeline takes its frames through this as it would from a
//! real camera.

use crate::camera::Lighting;
use crate::projector_link::read_frame;
use crate::world::World;
use folio_vision::frame_source::FrameSource;
use folio_vision::VisionError;
use opencv::core::Mat;
use std::path::PathBuf;

/// The projector's full white on the table, as a share of the working light.
pub const PROJECTOR_GAIN: f64 = 0.9;

/// The world's camera, the projector's light read from its frame file.
pub struct WorkcellCamera<'a> {
    world: &'a World,
    projector_frame: PathBuf,
    grabs: u64,
    seed: u64,
}

impl<'a> WorkcellCamera<'a> {
    /// The camera over `world`, whose projector writes its frames to `projector_frame`;
    /// `seed` starts the noise.
    pub fn new(world: &'a World, projector_frame: PathBuf, seed: u64) -> Self {
        Self {
            world,
            projector_frame,
            grabs: 0,
            seed,
        }
    }
}

impl FrameSource for WorkcellCamera<'_> {
    fn describe(&self) -> String {
        "the virtual workcell's camera".into()
    }

    fn grab(&mut self) -> Result<Option<Mat>, VisionError> {
        let name = self.describe();
        let lost = |problem: String| VisionError::FrameSource {
            source_name: name.clone(),
            problem,
        };
        let cast = read_frame(&self.projector_frame).map_err(|e| lost(e.to_string()))?;
        let lighting = Lighting {
            ambient: self.world.room_light(),
            projector_bgra: Some(&cast),
            projector_gain: PROJECTOR_GAIN,
        };
        self.grabs += 1;
        let frame = self
            .world
            .capture(&lighting, self.seed.wrapping_add(self.grabs))
            .map_err(|e| lost(e.to_string()))?;
        Ok(Some(frame))
    }
}
