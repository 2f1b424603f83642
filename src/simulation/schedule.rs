//! When an output is due: every N steps, every T seconds of simulated time,
//! or every T seconds of wall-clock time (Oceananigans' `IterationInterval`,
//! `TimeInterval` and `WallTimeInterval`). The run loop asks each output's
//! [`Due`] whether it fires at the state it has just reached; it keeps no
//! timer of its own.

use std::time::{Duration, Instant};

/// How often an output runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Schedule {
    /// At every step whose number is a multiple of `n` (steps count from the
    /// start of the run, so a resumed run keeps the same steps).
    Steps(u64),
    /// At the first step that reaches each multiple of this many seconds of
    /// simulated time.
    SimTime(f64),
    /// When this much wall-clock time has passed since it last ran.
    WallTime(Duration),
    /// Never while the run goes (an output may still run at its first and
    /// last state, as the run loop decides).
    Never,
}

impl Schedule {
    /// Every step.
    pub const EVERY_STEP: Schedule = Schedule::Steps(1);

    /// The number of steps of a [`Schedule::Steps`], else `None`.
    pub fn steps(&self) -> Option<u64> {
        match self {
            Schedule::Steps(n) => Some(*n),
            _ => None,
        }
    }
}

impl std::fmt::Display for Schedule {
    /// The schedule as the scene file writes it: `10 steps`, `0.5 s`,
    /// `60 s wall`, `never`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Schedule::Steps(1) => write!(f, "1 step"),
            Schedule::Steps(n) => write!(f, "{n} steps"),
            Schedule::SimTime(t) => write!(f, "{t} s"),
            Schedule::WallTime(d) => write!(f, "{} s wall", d.as_secs_f64()),
            Schedule::Never => write!(f, "never"),
        }
    }
}

/// A [`Schedule`] with the state it needs to decide: the next simulated
/// time it fires at, when it last fired on the wall clock.
#[derive(Clone, Copy, Debug)]
pub struct Due {
    schedule: Schedule,
    next_time: f64,
    last_wall: Instant,
}

/// Relative slack on a simulated-time boundary, so that `k × 0.1` reached by
/// summing steps of 0.02 s counts as reached despite rounding.
const TIME_SLACK: f64 = 1e-9;

impl Due {
    /// The schedule of a run that starts (or resumes) at simulated time
    /// `time` and wall-clock instant `now`.
    pub fn new(schedule: Schedule, time: f64, now: Instant) -> Self {
        let mut due = Due {
            schedule,
            next_time: f64::INFINITY,
            last_wall: now,
        };
        if let Schedule::SimTime(interval) = schedule {
            due.next_time = Self::next_multiple(time, interval);
        }
        due
    }

    /// The first multiple of `interval` strictly after `time` (with the slack).
    fn next_multiple(time: f64, interval: f64) -> f64 {
        if !(interval > 0.0 && interval.is_finite()) {
            return f64::INFINITY;
        }
        ((time + TIME_SLACK * interval) / interval).floor().max(0.0) * interval + interval
    }

    /// The schedule.
    pub fn schedule(&self) -> Schedule {
        self.schedule
    }

    /// Whether the output fires at the state of step `step`, time `time`,
    /// reached at `now`; firing advances the schedule.
    pub fn check(&mut self, step: u64, time: f64, now: Instant) -> bool {
        match self.schedule {
            Schedule::Steps(n) => n > 0 && step.is_multiple_of(n),
            Schedule::SimTime(interval) => {
                if time + TIME_SLACK * interval >= self.next_time {
                    self.next_time = Self::next_multiple(time, interval);
                    true
                } else {
                    false
                }
            }
            Schedule::WallTime(d) => {
                if now.duration_since(self.last_wall) >= d {
                    self.last_wall = now;
                    true
                } else {
                    false
                }
            }
            Schedule::Never => false,
        }
    }

    /// Whether the state of step `step`, time `time` lies on the schedule
    /// (a multiple of its steps or of its interval of simulated time); a
    /// wall-clock schedule has no such states.
    pub fn holds(&self, step: u64, time: f64) -> bool {
        match self.schedule {
            Schedule::Steps(n) => n > 0 && step.is_multiple_of(n),
            Schedule::SimTime(interval) => {
                let k = (time / interval).round();
                interval > 0.0 && (time - k * interval).abs() <= TIME_SLACK * interval
            }
            Schedule::WallTime(_) | Schedule::Never => false,
        }
    }

    /// Notes that the output ran at `now` outside its schedule (at the start
    /// or end of a run): a wall-clock schedule counts from there.
    pub fn ran(&mut self, now: Instant) {
        self.last_wall = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_fire_on_multiples_of_the_step_count() {
        let now = Instant::now();
        let mut d = Due::new(Schedule::Steps(3), 0.0, now);
        let fired: Vec<u64> = (1..=10).filter(|&s| d.check(s, 0.0, now)).collect();
        assert_eq!(fired, [3, 6, 9]);
        let mut never = Due::new(Schedule::Never, 0.0, now);
        assert!(!(1..100).any(|s| never.check(s, s as f64, now)));
    }

    #[test]
    fn a_state_lies_on_a_schedule_at_its_multiples_only() {
        let now = Instant::now();
        let steps = Due::new(Schedule::Steps(7), 0.0, now);
        assert!(steps.holds(252, 0.0) && !steps.holds(256, 0.0));
        let time = Due::new(Schedule::SimTime(0.1), 0.0, now);
        let t: f64 = (0..30).map(|_| 0.01).sum();
        assert!(time.holds(30, t) && !time.holds(31, t + 0.01));
        let wall = Due::new(Schedule::WallTime(Duration::from_secs(1)), 0.0, now);
        assert!(!wall.holds(0, 0.0));
    }

    #[test]
    fn simulated_time_fires_once_per_interval_despite_rounding() {
        let now = Instant::now();
        let mut d = Due::new(Schedule::SimTime(0.1), 0.0, now);
        let mut t = 0.0;
        let mut fired = Vec::new();
        for step in 1..=50u64 {
            t += 0.02;
            if d.check(step, t, now) {
                fired.push(step);
            }
        }
        // 0.1 s is reached at steps 5, 10, ... even though 5 × 0.02 rounds below 0.1.
        assert_eq!(fired, [5, 10, 15, 20, 25, 30, 35, 40, 45, 50]);
        // A step longer than the interval fires once, not once per multiple passed.
        let mut d = Due::new(Schedule::SimTime(0.1), 0.0, now);
        assert!(d.check(1, 0.35, now));
        assert!(!d.check(2, 0.38, now));
        assert!(d.check(3, 0.41, now));
        // Resumed at 0.33 s: the next boundary is 0.4 s.
        let mut d = Due::new(Schedule::SimTime(0.1), 0.33, now);
        assert!(!d.check(1, 0.39, now));
        assert!(d.check(2, 0.4, now));
    }

    #[test]
    fn wall_time_fires_when_the_interval_has_passed() {
        let t0 = Instant::now();
        let mut d = Due::new(Schedule::WallTime(Duration::from_millis(100)), 0.0, t0);
        assert!(!d.check(1, 0.0, t0 + Duration::from_millis(50)));
        assert!(d.check(2, 0.0, t0 + Duration::from_millis(120)));
        assert!(!d.check(3, 0.0, t0 + Duration::from_millis(180)));
        assert!(d.check(4, 0.0, t0 + Duration::from_millis(230)));
        d.ran(t0 + Duration::from_millis(300));
        assert!(!d.check(5, 0.0, t0 + Duration::from_millis(350)));
    }

    #[test]
    fn schedules_print_as_the_scene_writes_them() {
        assert_eq!(Schedule::Steps(10).to_string(), "10 steps");
        assert_eq!(Schedule::SimTime(0.5).to_string(), "0.5 s");
        assert_eq!(
            Schedule::WallTime(Duration::from_secs(60)).to_string(),
            "60 s wall"
        );
    }
}
