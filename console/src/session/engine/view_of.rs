//! The engine's view of the session for the panes: the fragments with their states, poses,
//! targets and pictures, the table picture, and the devices and calibration.

use super::{Engine, Failure, PREVIEW_PX};
use crate::session::picture::{picture_of, table_picture, target_region};
use crate::session::store::PlacementStatus;
use crate::session::view::{
    CalibrationView, CameraView, FragmentStatus, FragmentView, ProjectorView, RobotView, SessionView,
};
use folio_core::placement::PlacedBy;
use folio_core::CalibrationFile;
use folio_robot::wiring::VALVE_OUTPUT;
use nalgebra::Point2;
use opencv::prelude::*;
use std::path::PathBuf;
use std::time::SystemTime;

impl Engine {
    /// The view of everything, as the panes draw it.
    pub fn view(&self) -> Result<SessionView, Failure> {
        let state = self.state()?;
        let (active, _) = self.active_template(&state).unwrap_or((0, PathBuf::new()));
        let skipped = state.skipped();
        let mut fragments = Vec::new();
        for record in &state.fragments {
            let k = record.index;
            let last = state.last_placement(k);
            let pose = state.poses.get(&k);
            let status = match last.map(|p| p.status) {
                Some(PlacementStatus::Placed) => FragmentStatus::Placed,
                Some(PlacementStatus::Interrupted | PlacementStatus::InProgress) => FragmentStatus::Interrupted,
                _ if skipped.contains(&k) => FragmentStatus::Skipped,
                _ if pose.is_some() => FragmentStatus::Located,
                _ => FragmentStatus::NotLocated,
            };
            let located = self.located.get(&k);
            let target = match (&self.pipeline, pose) {
                (Some(pipeline), Some(pose)) => {
                    let t = pipeline
                        .area()
                        .target_of(&pose.template_t_frame, record.centroid_point());
                    let turn = pipeline
                        .hand_move(record, &pose.template_t_frame)
                        .map_or(f64::NAN, |m| m.turn_rad.to_degrees());
                    Some(([t.centre_m[0] * 1e3, t.centre_m[1] * 1e3], turn))
                }
                _ => None,
            };
            fragments.push(FragmentView {
                index: k,
                status,
                area_px: record.area_px,
                pose: pose.map(|p| (p.template_t_frame.angle_rad().to_degrees(), p.template_t_frame.scale())),
                target,
                verification: pose.map(|p| p.score),
                method: pose.map(|p| p.method.clone()).unwrap_or_default(),
                error: last.and_then(|p| p.record.error),
                placed_by: last
                    .filter(|p| p.status == PlacementStatus::Placed)
                    .map(|p| match p.record.placed_by {
                        PlacedBy::Robot => "robot".to_string(),
                        PlacedBy::Hand => "hand".to_string(),
                    }),
                note: last.and_then(|p| p.note.clone()),
                cutout: located
                    .filter(|l| !l.cutout.empty())
                    .and_then(|l| picture_of(&l.cutout, PREVIEW_PX).ok()),
                target_region: match (&self.pipeline, located) {
                    (Some(pipeline), Some(l)) => target_region(pipeline, l, PREVIEW_PX).ok(),
                    _ => None,
                },
            });
        }
        let table = self
            .last_frame
            .as_ref()
            .and_then(|frame| table_picture(frame, &state.fragments, &self.targets_in_frame(), &state.placed()).ok());
        let sample = self.last_sample;
        let limits = self.config.robot.motion_limits();
        Ok(SessionView {
            session: Some(self.session),
            templates: state.summary.templates.clone(),
            active_template: active,
            mode: state.summary.mode,
            fragments,
            table,
            robot: RobotView {
                address: self.config.robot.host.to_string(),
                link: self.robot_link.clone(),
                activity: self.robot_activity.clone(),
                tcp: sample.map(|s| s.tcp),
                air: sample.map(|s| s.digital_outputs & (1 << VALVE_OUTPUT) != 0),
                limits: (limits.max_speed, limits.max_acceleration),
            },
            projector: ProjectorView {
                socket: self.config.projector.socket_path().display().to_string(),
                link: self.projector_link.clone(),
                scene: self.scene.clone(),
            },
            camera: CameraView {
                source: self.camera.describe(),
                link: self.camera_link.clone(),
            },
            calibration: calibration_view(self.calibration.as_ref(), self.calibrated_at, self.robot_calibrated()),
        })
    }
}

impl Engine {
    /// Each located fragment's target centroid in camera-frame pixels.
    fn targets_in_frame(&self) -> Vec<(usize, Point2<f64>)> {
        let Some(pipeline) = &self.pipeline else {
            return Vec::new();
        };
        let Ok(map) = pipeline.map() else {
            return Vec::new();
        };
        self.located
            .values()
            .filter_map(|l| {
                let target = pipeline
                    .area()
                    .target_of(&l.template_t_frame, l.record.centroid_point());
                let pixel = map
                    .pixel_of_table(Point2::new(target.centre_m[0], target.centre_m[1]))
                    .ok()?;
                Some((l.record.index, pixel))
            })
            .collect()
    }
}

/// The calibration pane's data.
fn calibration_view(file: Option<&CalibrationFile>, at: Option<SystemTime>, valid: bool) -> CalibrationView {
    let Some(file) = file else {
        return CalibrationView::default();
    };
    let mut residuals = Vec::new();
    if let Some(camera) = &file.camera {
        residuals.push(("camera RMS".into(), format!("{:.3} px", camera.rms_px)));
    }
    if let Some(robot) = &file.robot {
        residuals.push((
            "hand-eye RMS".into(),
            format!("{:.3} mm, {:.3} deg", robot.rms_translation_mm, robot.rms_rotation_deg),
        ));
    }
    if let Some(projector) = &file.projector {
        residuals.push(("projector RMS".into(), format!("{:.3} px", projector.rms_px)));
    }
    let age = at.and_then(|t| t.elapsed().ok()).map(|d| match d.as_secs() {
        s if s < 120 => format!("{s} s old"),
        s if s < 7200 => format!("{} min old", s / 60),
        s if s < 172_800 => format!("{} h old", s / 3600),
        s => format!("{} days old", s / 86_400),
    });
    CalibrationView {
        parts: vec![
            ("camera".into(), file.camera.is_some()),
            ("table".into(), file.table.is_some()),
            ("projector".into(), file.projector.is_some()),
            ("robot".into(), file.robot.is_some()),
        ],
        age,
        residuals,
        valid,
    }
}
