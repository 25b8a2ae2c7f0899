//! The engine's placements: the robot's pick and place on a connection of its own, the
//! operator's placement by hand, the camera's measure of either, undo, and automatic
//! placement of every located fragment.

use super::{Engine, Failure, ROBOT_CONNECT_TIMEOUT};
use crate::session::store::{PlacementId, PlacementStatus};
use crate::session::view::Link;
use folio_core::job::{CancelToken, Progress};
use folio_core::overlay::Scene;
use folio_core::placement::{PlacedBy, PlacementError};
use folio_robot::pick_place::executor::{Cell, Stage};
use folio_robot::pick_place::PickPlaceConfig;
use folio_robot::wiring::{sensor_distance_m, VALVE_OUTPUT};
use opencv::core::Mat;
use opencv::prelude::*;

impl Engine {
    /// A fresh connection to the robot, its stop handle in the stop slot. Each motion gets
    /// its own, since a connection left idle holds a backlog of old RTDE samples.
    pub(super) fn connect_robot(&mut self) -> Result<Cell, Failure> {
        match Cell::connect(self.robot_addresses(), ROBOT_CONNECT_TIMEOUT) {
            Ok(cell) => {
                *self.stop.lock().unwrap_or_else(|p| p.into_inner()) = Some(cell.stop_handle());
                self.robot_link = Link::Up;
                Ok(cell)
            }
            Err(error) => {
                self.robot_link = Link::Down(error.to_string());
                Err(format!(
                    "the robot at {} is not reachable: {error}",
                    self.config.robot.host
                ))
            }
        }
    }

    /// Whether the calibration has every part the robot needs.
    pub(super) fn robot_calibrated(&self) -> bool {
        self.calibration
            .as_ref()
            .is_some_and(|c| c.camera.is_some() && c.table.is_some() && c.robot.is_some())
    }

    pub(super) fn robot_place(
        &mut self,
        k: usize,
        progress: &Progress,
        cancel: &CancelToken,
    ) -> Result<String, Failure> {
        if !self.robot_calibrated() {
            return Err("no motion without a calibration of camera, table and robot: press c".into());
        }
        let state = self.state()?;
        if state.placed().contains(&k) {
            return Err(format!("fragment {k} is placed already (u undoes it)"));
        }
        let interrupted = state
            .last_placement(k)
            .is_some_and(|p| p.status == PlacementStatus::Interrupted);
        if self.guided.as_ref().is_none_or(|(g, _)| *g != k) {
            self.guide(k)?;
        }
        let before = self
            .guided
            .as_ref()
            .map(|(_, frame)| frame.clone())
            .ok_or("no frame before the placement")?;
        let located = self.located(k)?.clone();
        let config = PickPlaceConfig::within(self.config.robot.motion_limits());
        let pipeline = self.pipeline([before.cols(), before.rows()])?;
        let plan = pipeline
            .robot_plan(&located.record, &located.template_t_frame, &config)
            .map_err(|e| e.to_string())?;
        let record = pipeline.placement_record(&located, PlacedBy::Robot);
        let mut cell = self.connect_robot()?;
        let placement = self
            .store
            .begin_placement(self.session, &record)
            .map_err(|e| e.to_string())?;
        // A fragment still on the cup after an interruption is carried on from where it is.
        let from = match cell.last_sample() {
            Some(sample) if interrupted && sample.digital_outputs & (1 << VALVE_OUTPUT) != 0 => Stage::Holding {
                air_on_at_m: sensor_distance_m(sample.analog_input0),
            },
            _ => Stage::Idle,
        };
        self.robot_activity = format!("placing fragment {k}");
        let outcome = cell.resume_job(&plan, from, progress, cancel);
        self.robot_activity = "idle".into();
        self.last_sample = cell.last_sample();
        if let Err(error) = outcome {
            let why = if error.was_stopped() {
                format!("stopped: {error}")
            } else {
                error.to_string()
            };
            self.store
                .interrupt_placement(placement, &why)
                .map_err(|e| e.to_string())?;
            return Err(format!("fragment {k}'s placement was interrupted: {why}"));
        }
        self.measure_and_finish(k, placement, &before, "by the robot")
    }

    pub(super) fn hand_placed(&mut self, k: usize) -> Result<String, Failure> {
        if self.state()?.placed().contains(&k) {
            return Err(format!("fragment {k} is placed already (u undoes it)"));
        }
        let located = self.located(k)?.clone();
        let Some((guided, before)) = self.guided.clone() else {
            return Err(format!("show fragment {k}'s target first (Enter), then place it"));
        };
        if guided != k {
            return Err(format!("the projector shows fragment {guided}'s target, not {k}'s"));
        }
        let record = self
            .pipeline([before.cols(), before.rows()])?
            .placement_record(&located, PlacedBy::Hand);
        let placement = self
            .store
            .begin_placement(self.session, &record)
            .map_err(|e| e.to_string())?;
        self.measure_and_finish(k, placement, &before, "by hand")
    }

    /// The error of the fragment placed since `before`, as the camera sees it; `None` when
    /// it is not seen in the reconstruction area.
    fn measure(&mut self, before: &Mat) -> Result<Option<PlacementError>, Failure> {
        self.show(Scene::default(), "nothing")?;
        let after = self.grab()?;
        let measured = self
            .pipeline([after.cols(), after.rows()])?
            .measure(&after, before)
            .map_err(|e| e.to_string())?;
        Ok(measured.map(|m| m.error))
    }

    /// Clears the projection, measures where fragment `k` lies now against the frame
    /// `before` its placement, and finishes `placement` with that error.
    fn measure_and_finish(
        &mut self,
        k: usize,
        placement: PlacementId,
        before: &Mat,
        by: &str,
    ) -> Result<String, Failure> {
        // The fragment is down whatever the check finds: a check that fails is said, and the
        // placement is finished without a measure rather than left under way.
        let error = match self.measure(before) {
            Ok(measured) => measured,
            Err(why) => {
                tracing::warn!("fragment {k}'s placement could not be measured: {why}");
                None
            }
        };
        self.store
            .finish_placement(placement, error)
            .map_err(|e| e.to_string())?;
        self.guided = None;
        Ok(match error {
            Some(e) => format!(
                "fragment {k} placed {by}: {:.2} mm, {:.2} deg off",
                e.distance_mm, e.angle_deg
            ),
            None => format!("fragment {k} placed {by}; the camera did not find it in the reconstruction area"),
        })
    }

    pub(super) fn undo(&mut self, k: usize) -> Result<String, Failure> {
        let state = self.state()?;
        let placement = state
            .placements
            .iter()
            .rev()
            .find(|p| p.record.fragment == k && p.status == PlacementStatus::Placed)
            .ok_or_else(|| format!("fragment {k} is not placed"))?;
        self.store
            .undo_placement(placement.id, "undone by the operator")
            .map_err(|e| e.to_string())?;
        Ok(format!(
            "fragment {k}'s placement undone: take it off the reconstruction area"
        ))
    }

    pub(super) fn place_all(&mut self, progress: &Progress, cancel: &CancelToken) -> Result<String, Failure> {
        let state = self.state()?;
        let placed = state.placed();
        let skipped = state.skipped();
        let waiting: Vec<usize> = self
            .located
            .keys()
            .copied()
            .filter(|k| !placed.contains(k) && !skipped.contains(k))
            .collect();
        let mut done = 0;
        for k in &waiting {
            if cancel.is_cancelled() {
                return Err(format!("automatic placement stopped after {done} of {}", waiting.len()));
            }
            let said = self.robot_place(*k, progress, cancel)?;
            tracing::info!("{said}");
            done += 1;
        }
        Ok(format!("{done} fragments placed"))
    }
}
