//! Pick and place of one fragment: the plan from where it lies in the detection area to its
//! target in the reconstruction area, checked against the cell's limits before anything is
//! sent, and (`executor`) its execution on a controller with the vacuum gripper.
//!
//! The plan, as in the study: above the fragment at the approach height, a slow descent with
//! the air switched on when the distance sensor reads less than the threshold (before the cup
//! touches), a short settle, the lift, the transfer with the tool turned by the fragment's
//! rotation, a slow descent onto the target, the air off, a pause for the fragment to let go,
//! and the retreat.

pub mod executor;

use crate::kinematics;
use crate::motion::limits::{MotionLimits, PoseBreach, TooFast};
use crate::motion::path::{tool_down, Waypoint};
pub use folio_core::placement::TablePose;
use nalgebra::Vector3;

/// The longest settle or release wait accepted, seconds.
pub const MAX_WAIT_S: f64 = 60.0;

/// Heights, speeds and the gripper's timing.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PickPlaceConfig {
    /// Height above the fragment (or target) where descents start and lifts end, metres.
    pub approach_height: f64,
    /// Speed of the transfers, m/s.
    pub travel_speed: f64,
    /// Speed of the descents and of the first lift, m/s.
    pub descent_speed: f64,
    /// Acceleration of every move, m/s².
    pub acceleration: f64,
    /// The air goes on when the distance sensor reads less than this, metres.
    pub air_on_below: f64,
    /// Wait after the cup reaches the fragment, seconds.
    pub settle_s: f64,
    /// Wait after the air goes off at the target, seconds.
    pub release_s: f64,
    /// The limits.
    pub limits: MotionLimits,
}

impl Default for PickPlaceConfig {
    fn default() -> Self {
        Self {
            approach_height: 0.05,
            travel_speed: 0.2,
            descent_speed: 0.02,
            acceleration: 0.5,
            air_on_below: 0.01,
            settle_s: 0.3,
            release_s: 0.3,
            limits: MotionLimits::default(),
        }
    }
}

impl PickPlaceConfig {
    /// The default heights and timing with speeds and acceleration slowed to fit `limits`,
    /// which become the plan's limits.
    pub fn within(limits: MotionLimits) -> Self {
        let default = Self::default();
        Self {
            travel_speed: default.travel_speed.min(limits.max_speed),
            descent_speed: default.descent_speed.min(limits.max_speed),
            acceleration: default.acceleration.min(limits.max_acceleration),
            limits,
            ..default
        }
    }
}

/// A checked plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PickPlacePlan {
    /// To above the fragment, then down to it (the air goes on during this descent).
    pub descend_to_pick: [Waypoint; 2],
    /// Up, across (turning; by way of a point clear of the base when the straight line
    /// would pass over it, see [`BASE_CLEARANCE_M`]), down onto the target.
    pub carry: Vec<Waypoint>,
    /// Up from the target.
    pub retreat: Waypoint,
    /// The gripper's settings.
    pub config: PickPlaceConfig,
}

/// Why a pick and place cannot be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A number is not finite or a setting is out of range.
    #[error("invalid pick-and-place input: {0}")]
    Invalid(String),
    /// A waypoint lies outside the workspace box.
    #[error("the {what} waypoint [{:.4}, {:.4}, {:.4}] m is outside the workspace box", .at[0], .at[1], .at[2])]
    OutsideWorkspace {
        /// Which waypoint.
        what: &'static str,
        /// Where.
        at: [f64; 3],
    },
    /// A speed or acceleration beyond the limits.
    #[error("the {what} of {value} exceeds the limit of {limit}")]
    TooFast {
        /// Speed or acceleration.
        what: &'static str,
        /// Asked for.
        value: f64,
        /// Allowed.
        limit: f64,
    },
    /// The arm cannot reach a waypoint.
    #[error("the {what} waypoint is out of the arm's reach: {reason}")]
    Unreachable {
        /// Which waypoint.
        what: &'static str,
        /// The kinematics' reason.
        reason: String,
    },
}

/// The carry passes at least this far from the base's axis, metres: nearer, the wrist would
/// have to pass through the arm's own shoulder, and the controller stops the move.
pub const BASE_CLEARANCE_M: f64 = 0.15;

/// The distance from the base's axis of the straight move from `a` to `b` (x and y only).
fn axis_distance(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let (a, b) = (a.xy(), b.xy());
    let d = b - a;
    let t = if d.norm_squared() > 0.0 {
        (-a.dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t).norm()
}

/// A point to pass by on the way from `from` to `to` when the straight line would come
/// nearer the base's axis than [`BASE_CLEARANCE_M`]: off the line's side away from the axis,
/// pushed out until both legs are clear; `None` when the straight line is clear (or no point
/// within 0.5 m of the axis clears it, which the workspace check then refuses).
fn carry_via(from: &Vector3<f64>, to: &Vector3<f64>) -> Option<Vector3<f64>> {
    if axis_distance(from, to) >= BASE_CLEARANCE_M {
        return None;
    }
    let d = (to - from).xy();
    let mut side = nalgebra::Vector2::new(-d.y, d.x).try_normalize(1e-12)?;
    if side.dot(&((from + to).xy() / 2.0)) < 0.0 {
        side = -side;
    }
    let start = from.xy().norm().max(to.xy().norm()).max(BASE_CLEARANCE_M);
    (0..12)
        .map(|k| start * 1.1_f64.powi(k))
        .map(|radius| {
            let via = side * radius;
            Vector3::new(via.x, via.y, from.z.max(to.z))
        })
        .find(|via| axis_distance(from, via).min(axis_distance(via, to)) >= BASE_CLEARANCE_M)
}

/// Plans the move of the fragment lying at `pick` to `place`. The tool picks with its yaw at
/// zero and places turned by the fragment's rotation (wrapped to at most half a turn).
/// Every waypoint is checked against the workspace box and the arm's reach, every speed and
/// acceleration against the limits.
pub fn plan(pick: &TablePose, place: &TablePose, config: &PickPlaceConfig) -> Result<PickPlacePlan, PlanError> {
    let finite = pick.position.iter().chain(&place.position).all(|v| v.is_finite())
        && pick.yaw_rad.is_finite()
        && place.yaw_rad.is_finite();
    if !finite {
        return Err(PlanError::Invalid("a pick or place pose is not finite".into()));
    }
    if !(config.approach_height > config.air_on_below && config.air_on_below > 0.0) {
        return Err(PlanError::Invalid(format!(
            "the approach height ({} m) must be above the air-on distance ({} m), which must be positive",
            config.approach_height, config.air_on_below
        )));
    }
    let wait = |s: f64| (0.0..=MAX_WAIT_S).contains(&s);
    if !(wait(config.settle_s) && wait(config.release_s)) {
        return Err(PlanError::Invalid(format!(
            "the settle and release times ({} s, {} s) must be 0 to {MAX_WAIT_S} s",
            config.settle_s, config.release_s
        )));
    }
    let limits = &config.limits;
    let speeds = [
        ("travel speed", config.travel_speed),
        ("descent speed", config.descent_speed),
    ];
    limits
        .check_rates(&speeds, config.acceleration)
        .map_err(|TooFast { what, value, limit }| PlanError::TooFast { what, value, limit })?;
    let turn = kinematics::wrap_angle(place.yaw_rad - pick.yaw_rad);
    let at = |p: &[f64; 3], up: f64| Vector3::new(p[0], p[1], p[2] + up);
    let (up, travel, slow, a) = (
        config.approach_height,
        config.travel_speed,
        config.descent_speed,
        config.acceleration,
    );
    let waypoint = |position, yaw, speed| Waypoint {
        pose: tool_down(position, yaw),
        speed,
        acceleration: a,
    };
    let plan = PickPlacePlan {
        descend_to_pick: [
            waypoint(at(&pick.position, up), 0.0, travel),
            waypoint(at(&pick.position, 0.0), 0.0, slow),
        ],
        carry: std::iter::once(waypoint(at(&pick.position, up), 0.0, slow))
            .chain(
                carry_via(&at(&pick.position, up), &at(&place.position, up))
                    .map(|via| waypoint(via, turn / 2.0, travel)),
            )
            .chain([
                waypoint(at(&place.position, up), turn, travel),
                waypoint(at(&place.position, 0.0), turn, slow),
            ])
            .collect(),
        retreat: waypoint(at(&place.position, up), turn, slow),
        config: *config,
    };
    let carried = plan.carry.len();
    let carry_names = plan.carry.iter().enumerate().map(|(k, waypoint)| {
        let what = match k {
            0 => "lift",
            k if k + 2 == carried => "place approach",
            k if k + 1 == carried => "place",
            _ => "carry via",
        };
        (what, waypoint)
    });
    let named = [
        ("pick approach", &plan.descend_to_pick[0]),
        ("pick", &plan.descend_to_pick[1]),
    ]
    .into_iter()
    .chain(carry_names)
    .chain([("retreat", &plan.retreat)]);
    for (what, waypoint) in named {
        limits.check_pose(&waypoint.pose).map_err(|breach| match breach {
            PoseBreach::OutsideWorkspace { at } => PlanError::OutsideWorkspace { what, at },
            PoseBreach::Unreachable { .. } => PlanError::Unreachable {
                what,
                reason: "no joint solution".into(),
            },
        })?;
    }
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_config_within_tighter_limits_is_slowed_to_them_and_plans() {
        let limits = MotionLimits {
            max_speed: 0.01,
            max_acceleration: 0.3,
            ..MotionLimits::default()
        };
        let config = PickPlaceConfig::within(limits);
        assert_eq!(
            (config.travel_speed, config.descent_speed, config.acceleration),
            (0.01, 0.01, 0.3)
        );
        assert_eq!(config.limits, limits);
        assert_eq!(
            PickPlaceConfig::within(MotionLimits::default()),
            PickPlaceConfig::default()
        );
        let pose = |x: f64| TablePose {
            position: [x, -0.25, 0.0002],
            yaw_rad: 0.0,
        };
        assert!(plan(&pose(0.2), &pose(0.3), &config).is_ok());
        let too_fast = PickPlaceConfig {
            limits,
            ..PickPlaceConfig::default()
        };
        assert!(plan(&pose(0.2), &pose(0.3), &too_fast).is_err());
    }

    #[test]
    fn a_carry_over_the_base_goes_round_it() {
        let pick = TablePose {
            position: [-0.2, 0.05, 0.0002],
            yaw_rad: 0.0,
        };
        let place = TablePose {
            position: [0.21, -0.04, 0.0002],
            yaw_rad: 1.0,
        };
        let plan = plan(&pick, &place, &PickPlaceConfig::default()).unwrap();
        assert_eq!(plan.carry.len(), 4, "a point to pass by");
        for pair in plan.carry.windows(2) {
            let (a, b) = (pair[0].pose.position(), pair[1].pose.position());
            assert!(axis_distance(&a, &b) >= BASE_CLEARANCE_M * 0.99, "{a} -> {b}");
        }
        let clear = TablePose {
            position: [0.25, -0.2, 0.0002],
            yaw_rad: 0.0,
        };
        let beside = TablePose {
            position: [0.05, -0.32, 0.0002],
            yaw_rad: 0.0,
        };
        assert_eq!(
            super::plan(&clear, &beside, &PickPlaceConfig::default())
                .unwrap()
                .carry
                .len(),
            3
        );
    }

    #[test]
    fn the_plan_descends_carries_turning_and_retreats() {
        let pick = TablePose {
            position: [0.25, -0.2, 0.0002],
            yaw_rad: 0.3,
        };
        let place = TablePose {
            position: [-0.25, -0.2, 0.0002],
            yaw_rad: 0.3 + 3.5,
        };
        let plan = plan(&pick, &place, &PickPlaceConfig::default()).unwrap();
        let [above, down] = plan.descend_to_pick;
        assert!((above.pose.position().z - 0.0502).abs() < 1e-12 && (down.pose.position().z - 0.0002).abs() < 1e-12);
        assert_eq!(down.speed, 0.02);
        // 3.5 rad is turned the short way round: -2.78 rad.
        let placed = plan.carry[2].pose.to_rigid();
        let x = placed.rotation() * Vector3::x();
        assert!((x.y.atan2(x.x) - (3.5 - std::f64::consts::TAU)).abs() < 1e-9);
        assert!(
            (placed.rotation() * Vector3::z()).z < -0.999_999,
            "the tool points down"
        );
    }

    #[test]
    fn limits_are_checked_before_anything_is_sent() {
        let pick = TablePose {
            position: [0.25, -0.2, 0.0],
            yaw_rad: 0.0,
        };
        let far = TablePose {
            position: [0.9, 0.0, 0.0],
            yaw_rad: 0.0,
        };
        let config = PickPlaceConfig::default();
        assert!(matches!(
            plan(&pick, &far, &config),
            Err(PlanError::OutsideWorkspace {
                what: "place approach",
                ..
            })
        ));
        let fast = PickPlaceConfig {
            travel_speed: 0.5,
            ..config
        };
        assert!(matches!(
            plan(&pick, &pick, &fast),
            Err(PlanError::TooFast {
                what: "travel speed",
                ..
            })
        ));
        let nan = TablePose {
            position: [f64::NAN, 0.0, 0.0],
            yaw_rad: 0.0,
        };
        assert!(matches!(plan(&nan, &pick, &config), Err(PlanError::Invalid(_))));
    }
}
