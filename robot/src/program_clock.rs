//! Following a program sent to the controller through RTDE's `runtime_state`: it must start
//! playing within [`START_DEADLINE`] of being sent and stop within its own deadline. The
//! pick-and-place executor and the contour tracer both watch their programs this way.

use std::time::{Duration, Instant};

/// RTDE's runtime state of a playing program.
pub const PLAYING: u32 = 2;

/// A program must start playing within this long of being sent.
pub const START_DEADLINE: Duration = Duration::from_secs(2);

/// Where a watched program stands after a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgramState {
    /// Not started yet, or playing, within its deadlines.
    Pending,
    /// It played and has stopped.
    Finished,
    /// It did not start within [`START_DEADLINE`].
    NeverStarted,
    /// It did not finish within its deadline.
    Overran,
}

/// The clock of one program, from the moment it was sent.
#[derive(Debug, Clone, Copy)]
pub struct ProgramClock {
    sent: Instant,
    finish_within: Duration,
    started: bool,
}

impl ProgramClock {
    /// A clock started now, for a program that must finish within `finish_within`.
    pub fn start(finish_within: Duration) -> Self {
        Self {
            sent: Instant::now(),
            finish_within,
            started: false,
        }
    }

    /// Whether the program has been seen playing.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Takes one sample's `runtime_state` into account.
    pub fn observe(&mut self, runtime_state: u32) -> ProgramState {
        let playing = runtime_state == PLAYING;
        self.started |= playing;
        let elapsed = self.sent.elapsed();
        if self.started && !playing {
            ProgramState::Finished
        } else if !self.started && elapsed > START_DEADLINE {
            ProgramState::NeverStarted
        } else if elapsed > self.finish_within {
            ProgramState::Overran
        } else {
            ProgramState::Pending
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_program_is_finished_once_it_has_played_and_stopped() {
        let mut clock = ProgramClock::start(Duration::from_secs(10));
        assert_eq!(clock.observe(1), ProgramState::Pending, "stopped, but not yet started");
        assert!(!clock.started());
        assert_eq!(clock.observe(PLAYING), ProgramState::Pending);
        assert!(clock.started());
        assert_eq!(clock.observe(1), ProgramState::Finished);
        let mut late = ProgramClock::start(Duration::ZERO);
        std::thread::sleep(Duration::from_millis(2));
        assert_eq!(late.observe(PLAYING), ProgramState::Overran);
    }
}
