//! Runs a [`PickPlacePlan`] on a controller: URScript programs for the moves (one per phase,
//! each sent whole), RTDE at 500 Hz to watch the arm, the distance sensor and the program, and
//! RTDE inputs to switch the valve the moment the sensor reads less than the threshold during
//! the descent. Every phase has a deadline; a protective stop, a fragment that is not on the
//! cup after the lift, or a lost connection ends the pick and place with the reason, and
//! [`Cell::progress`] says how far it got, so that [`Cell::resume`] on a new connection can
//! go on safely.

use super::{PickPlacePlan, Waypoint};
use crate::client::dashboard::DashboardClient;
use crate::client::script::ScriptClient;
use crate::client::ClientError;
use crate::program_clock::{ProgramClock, ProgramState, PLAYING, START_DEADLINE};
use crate::rtde::client::{Recipe, RtdeClient};
use crate::rtde::{RtdeError, Value};
use crate::urscript;
use crate::wiring::{sensor_distance_m, SENSOR_INPUT, VALVE_OUTPUT};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// The longest a phase may take before the pick and place is abandoned.
const PHASE_DEADLINE: Duration = Duration::from_secs(60);

/// Where a controller's three interfaces listen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellAddresses {
    /// Dashboard server (29999).
    pub dashboard: SocketAddr,
    /// Secondary interface (30002).
    pub secondary: SocketAddr,
    /// RTDE (30004).
    pub rtde: SocketAddr,
}

/// Why a pick and place did not complete.
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    /// The dashboard or the secondary interface failed.
    #[error(transparent)]
    Client(#[from] ClientError),
    /// RTDE failed or the connection was lost.
    #[error("during {phase}: {source}")]
    Rtde {
        /// What was happening.
        phase: &'static str,
        /// The cause.
        source: RtdeError,
    },
    /// The controller went into a protective stop.
    #[error("protective stop during {0}: the controller stopped the arm")]
    ProtectiveStop(&'static str),
    /// The distance sensor never read less than the threshold during the descent.
    #[error(
        "the distance sensor never read less than {threshold_mm} mm during the descent: no fragment under the cup?"
    )]
    NothingBelow {
        /// The threshold.
        threshold_mm: f64,
    },
    /// After the lift the fragment was not on the cup.
    #[error("the fragment did not come up with the cup (the sensor reads {reading_mm:.1} mm)")]
    NotPicked {
        /// What the sensor read after the lift.
        reading_mm: f64,
    },
    /// A phase took too long.
    #[error("{0} did not finish in time")]
    Deadline(&'static str),
}

/// How far a pick and place got, to go on from after a lost connection ([`Cell::resume`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress {
    /// Nothing under way.
    Idle,
    /// Going down to the fragment; the air may be on.
    Picking,
    /// The fragment was picked: the air is on.
    Holding {
        /// The sensor's reading when the air went on, metres.
        air_on_at_m: f64,
    },
    /// The fragment was laid on its target.
    Released {
        /// The sensor's reading when the air went on, metres.
        air_on_at_m: f64,
        /// The TCP pose where the air went off.
        released_at: [f64; 6],
    },
}

/// What a finished pick and place reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PickReport {
    /// The sensor's height above the fragment when the air went on, metres.
    pub air_on_at_m: f64,
    /// The TCP pose where the air went off, `[x, y, z, rx, ry, rz]`.
    pub released_at: [f64; 6],
    /// How long it took, seconds.
    pub seconds: f64,
}

/// The air must be seen switched within this long of the command.
const VALVE_DEADLINE: Duration = Duration::from_millis(500);

/// One RTDE sample of what the executor watches.
#[derive(Debug, Clone, Copy)]
struct Watch {
    tcp: [f64; 6],
    sensor_m: f64,
    runtime_state: u32,
    safety_mode: i32,
    air_on: bool,
}

/// The output recipe's variables, in [`Watch`]'s order.
const WATCHED: [&str; 5] = [
    "actual_TCP_pose",
    "standard_analog_input0",
    "runtime_state",
    "safety_mode",
    "actual_digital_output_bits",
];

/// A controller with the gripper, connected on all three interfaces.
pub struct Cell {
    dashboard: DashboardClient,
    scripts: ScriptClient,
    rtde: RtdeClient,
    valve: Recipe,
    progress: Progress,
}

impl Cell {
    /// Connects to the three interfaces and starts the RTDE stream.
    pub fn connect(addresses: CellAddresses, timeout: Duration) -> Result<Self, ExecError> {
        let rtde_error = |source| ExecError::Rtde {
            phase: "connecting",
            source,
        };
        let dashboard = DashboardClient::connect(addresses.dashboard, timeout)?;
        let scripts = ScriptClient::connect(addresses.secondary, timeout)?;
        let mut rtde = RtdeClient::connect(addresses.rtde, timeout).map_err(rtde_error)?;
        debug_assert_eq!(SENSOR_INPUT, 0, "WATCHED reads standard_analog_input0");
        rtde.setup_outputs(&WATCHED, 500.0).map_err(rtde_error)?;
        let valve = rtde
            .setup_inputs(&["standard_digital_output_mask", "standard_digital_output"])
            .map_err(rtde_error)?;
        rtde.start().map_err(rtde_error)?;
        Ok(Self {
            dashboard,
            scripts,
            rtde,
            valve,
            progress: Progress::Idle,
        })
    }

    fn watch(&mut self, phase: &'static str) -> Result<Watch, ExecError> {
        let values = self
            .rtde
            .receive()
            .map_err(|source| ExecError::Rtde { phase, source })?;
        let malformed = || ExecError::Rtde {
            phase,
            source: RtdeError::Malformed("the watched variables have unexpected types".into()),
        };
        match values[..] {
            [Value::Vector6D(tcp), Value::Double(volts), Value::UInt32(runtime_state), Value::Int32(safety_mode), Value::UInt64(outputs)] =>
            {
                let watch = Watch {
                    tcp,
                    sensor_m: sensor_distance_m(volts),
                    runtime_state,
                    safety_mode,
                    air_on: outputs & (1 << VALVE_OUTPUT) != 0,
                };
                if watch.safety_mode != 1 {
                    return Err(ExecError::ProtectiveStop(phase));
                }
                Ok(watch)
            }
            _ => Err(malformed()),
        }
    }

    fn set_air(&mut self, on: bool) -> Result<(), ExecError> {
        let bit = 1u8 << VALVE_OUTPUT;
        let values = [Value::UInt8(bit), Value::UInt8(if on { bit } else { 0 })];
        self.rtde
            .send_inputs(&self.valve, &values)
            .map_err(|source| ExecError::Rtde {
                phase: "switching the air",
                source,
            })
    }

    /// Switches the air and waits until the controller reports the valve output switched.
    fn switch_air_and_confirm(&mut self, on: bool) -> Result<(), ExecError> {
        self.set_air(on)?;
        self.watch_until("switching the air", VALVE_DEADLINE, |watch| watch.air_on == on)
    }

    /// Reads the stream until a sample satisfies `done`; a deadline error for `phase` when
    /// none has within `deadline`.
    fn watch_until(
        &mut self,
        phase: &'static str,
        deadline: Duration,
        done: impl Fn(&Watch) -> bool,
    ) -> Result<(), ExecError> {
        let asked = Instant::now();
        while !done(&self.watch(phase)?) {
            if asked.elapsed() > deadline {
                return Err(ExecError::Deadline(phase));
            }
        }
        Ok(())
    }

    /// Sends the moves as one program and watches until it has played, calling `each` on
    /// every sample (which may stop the phase with an error).
    fn run_moves(
        &mut self,
        phase: &'static str,
        moves: &[Waypoint],
        mut each: impl FnMut(&mut Self, &Watch) -> Result<(), ExecError>,
    ) -> Result<Watch, ExecError> {
        let body: Vec<String> = moves.iter().map(Waypoint::movel_call).collect();
        self.stop_playing_program(phase)?;
        self.scripts
            .send_program(&urscript::program("folio_pick_place", &body))?;
        let mut clock = ProgramClock::start(PHASE_DEADLINE);
        loop {
            let watch = self.watch(phase)?;
            let state = clock.observe(watch.runtime_state);
            if let Err(error) = each(self, &watch) {
                let _ = self.dashboard.stop();
                return Err(error);
            }
            match state {
                ProgramState::Pending => {}
                ProgramState::Finished => return Ok(watch),
                ProgramState::NeverStarted | ProgramState::Overran => {
                    let _ = self.dashboard.stop();
                    return Err(ExecError::Deadline(phase));
                }
            }
        }
    }

    /// Stops a program that is still playing (one a lost connection left running; on resuming
    /// it is still carrying the arm) and waits until the controller reports it stopped. Its
    /// "playing" would otherwise be taken for the next program's, and the controller's moment
    /// between the two programs for that program's end.
    fn stop_playing_program(&mut self, phase: &'static str) -> Result<(), ExecError> {
        if self.watch(phase)?.runtime_state != PLAYING {
            return Ok(());
        }
        // It may end by itself before the command arrives, which then fails; the samples say.
        let _ = self.dashboard.stop();
        self.watch_until(phase, START_DEADLINE, |watch| watch.runtime_state != PLAYING)
    }

    /// Reads the stream for `seconds` (so that it does not back up) and returns the last sample.
    fn pause(&mut self, phase: &'static str, seconds: f64) -> Result<Watch, ExecError> {
        let until = Instant::now() + Duration::from_secs_f64(seconds);
        loop {
            let watch = self.watch(phase)?;
            if Instant::now() >= until {
                return Ok(watch);
            }
        }
    }

    /// How far the last pick and place got.
    pub fn progress(&self) -> Progress {
        self.progress
    }

    /// Picks the fragment and places it as planned.
    pub fn pick_and_place(&mut self, plan: &PickPlacePlan) -> Result<PickReport, ExecError> {
        self.resume(plan, Progress::Idle)
    }

    /// Goes on with a pick and place that stopped at `from` (typically [`Self::progress`] of
    /// the cell whose connection was lost, with a new cell connected to the same controller):
    /// - before the fragment was held, the air goes off, the arm backs off to the approach
    ///   height and the pick starts again;
    /// - holding it, the sensor must still see it on the cup, and the carry starts again from
    ///   wherever the arm is (up, across, down);
    /// - released, the arm retreats.
    pub fn resume(&mut self, plan: &PickPlacePlan, from: Progress) -> Result<PickReport, ExecError> {
        let start = Instant::now();
        self.progress = from;
        let (air_on_at_m, released_at) = match from {
            Progress::Idle | Progress::Picking => {
                if from == Progress::Picking {
                    self.switch_air_and_confirm(false)?;
                    self.run_moves("backing off", &[plan.descend_to_pick[0]], |_, _| Ok(()))?;
                }
                let air_on_at_m = self.pick(plan)?;
                (air_on_at_m, self.carry_and_release(plan)?)
            }
            Progress::Holding { air_on_at_m } => (air_on_at_m, self.carry_and_release(plan)?),
            Progress::Released {
                air_on_at_m,
                released_at,
            } => (air_on_at_m, released_at),
        };
        self.run_moves("the retreat", &[plan.retreat], |_, _| Ok(()))?;
        self.progress = Progress::Idle;
        Ok(PickReport {
            air_on_at_m,
            released_at,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Down to the fragment; the air goes on as soon as the sensor sees it close enough.
    /// Returns the sensor's reading when it did.
    fn pick(&mut self, plan: &PickPlacePlan) -> Result<f64, ExecError> {
        let config = plan.config;
        let approach_z = plan.descend_to_pick[0].pose.0[2];
        let mut air_on_at = None;
        self.switch_air_and_confirm(false)?;
        self.progress = Progress::Picking;
        self.run_moves("the descent to the fragment", &plan.descend_to_pick, |cell, watch| {
            let descending = watch.tcp[2] < approach_z - 1e-3;
            if air_on_at.is_none() && descending && watch.sensor_m < config.air_on_below {
                cell.set_air(true)?;
                air_on_at = Some(watch.sensor_m);
            }
            Ok(())
        })?;
        let Some(air_on_at_m) = air_on_at else {
            self.run_moves("the retreat", &[plan.descend_to_pick[0]], |_, _| Ok(()))?;
            self.progress = Progress::Idle;
            return Err(ExecError::NothingBelow {
                threshold_mm: config.air_on_below * 1e3,
            });
        };
        self.pause("the settle", config.settle_s)?;
        self.progress = Progress::Holding { air_on_at_m };
        Ok(air_on_at_m)
    }

    /// Up, across and down, then the air off and the pause; once up, the fragment must be on
    /// the cup. Returns the TCP pose where the air went off.
    fn carry_and_release(&mut self, plan: &PickPlacePlan) -> Result<[f64; 6], ExecError> {
        let config = plan.config;
        let lifted_z = plan.carry[0].pose.0[2] - 1e-3;
        let mut checked = false;
        let carried = self.run_moves("the carry", &plan.carry, |_, watch| {
            if !checked && watch.tcp[2] >= lifted_z {
                checked = true;
                if watch.sensor_m > config.air_on_below {
                    return Err(ExecError::NotPicked {
                        reading_mm: watch.sensor_m * 1e3,
                    });
                }
            }
            Ok(())
        });
        let placed = match carried {
            Ok(watch) => watch,
            Err(error) => {
                if matches!(error, ExecError::NotPicked { .. }) {
                    self.switch_air_and_confirm(false)?;
                    self.progress = Progress::Idle;
                }
                return Err(error);
            }
        };
        self.switch_air_and_confirm(false)?;
        self.pause("the release", config.release_s)?;
        if let Progress::Holding { air_on_at_m } = self.progress {
            self.progress = Progress::Released {
                air_on_at_m,
                released_at: placed.tcp,
            };
        }
        Ok(placed.tcp)
    }
}
