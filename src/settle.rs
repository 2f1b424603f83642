//! When a run is at rest (`time.settle`): the rule, stated once in
//! docs/method.md §7 ("At rest"), and the state it keeps between window
//! boundaries, which a checkpoint carries so that a resumed run settles
//! where the unbroken one would.
//!
//! The rule looks at the two quantities that say what the rod's shape is
//! doing, both blind to a rigid motion of the whole rod: the elastic energy
//! `E` (the twist still spinning out through the free ends, a bend still
//! relaxing) and the writhe `Wr` (a coil still tightening or a loop still
//! turning into a plectoneme). Each is sampled at the boundaries of windows
//! of `W` seconds of simulated time (`t = W, 2W, …`). With `Δ_n` the change
//! of a quantity over window `n` and `S` its scale,
//!
//! - `S_E = max(E(0), E_n)`, the elastic energy the run started with (the
//!   energy the motion has to spend), and `S_Wr = max(|Wr_n|, 1)` turns;
//! - the quantity is **still** when `|Δ_n| ≤ 1e-11 S` (it no longer moves
//!   beyond round-off, whatever its last two changes' ratio), or when the
//!   changes decay,
//!   `r = |Δ_n| / |Δ_{n-1}| < 1`, and the last change with all the changes a
//!   geometric decay at that ratio projects after it add up to at most
//!   `ε S`: `|Δ_n| / (1 - r) ≤ ε S`;
//! - the run is **at rest** at the second of two boundaries in a row at
//!   which both quantities are still.
//!
//! A rod that drifts or turns as a whole changes neither `E` nor `Wr`, so a
//! drift does not keep a run going; a coil that tightens at a steady rate
//! does (`r ≈ 1` projects no end), however slowly it moves. For a quantity
//! decaying like `e^{-t/T}` the ratio is `r = e^{-W/T}`, so the rule stops
//! once what is left to change is `ε S`, and [`SettleState::report`] gives
//! `T` for each quantity at the end of a run that did not settle.

use serde::{Deserialize, Serialize};

/// The settle rule's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SettleRule {
    /// ε: the largest change, as a fraction of the quantity's scale, that a
    /// run at rest may still have ahead of it.
    pub tolerance: f64,
    /// W: the window between samples, s.
    pub window: f64,
}

/// The change over a window, as a fraction of the quantity's scale, below
/// which it counts as not moving at all, whatever the ratio of its last two
/// changes: above the round-off of the sums (the elastic energy over M
/// segments, about 1e-15 of itself; the writhe over M² pairs, about 1e-13
/// turns), below any motion the ratio can follow. A floor tied to ε
/// instead would stop a run on a buckle still growing out of a quiet rod.
pub const ROUND_OFF: f64 = 1e-11;

/// The window `"auto"` picks at viscosity `mu`: `max(1 s, 5 μ·s)`. In a
/// creeping flow every time grows like μ (the twist runs out of the rod in
/// about 6 μ·s, the slowest bend relaxes in about 100 μ·s: docs/method.md
/// §7), and below μ = 0.2 a second resolves the fast transients.
pub fn auto_window(viscosity: f64) -> f64 {
    (5.0 * viscosity).max(1.0)
}

/// One sampled quantity: its last value and its last two changes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Track {
    /// The value at the last boundary.
    pub value: f64,
    /// The change over the last window (`Δ_n`).
    pub change: f64,
    /// The change over the window before it (`Δ_{n-1}`).
    pub previous_change: f64,
}

impl Track {
    fn push(&mut self, value: f64) {
        self.previous_change = self.change;
        self.change = value - self.value;
        self.value = value;
    }

    /// `r = |Δ_n| / |Δ_{n-1}|` (infinite when the window before did not
    /// move and this one did, 0 when neither did).
    pub fn ratio(&self) -> f64 {
        let (a, b) = (self.previous_change.abs(), self.change.abs());
        if b == 0.0 {
            0.0
        } else if a == 0.0 {
            f64::INFINITY
        } else {
            b / a
        }
    }

    /// The change the rule counts as still ahead: `|Δ_n| / (1 - r)`, or
    /// infinite when the changes do not decay (`r ≥ 1`).
    pub fn projected(&self) -> f64 {
        let r = self.ratio();
        if r < 1.0 {
            self.change.abs() / (1.0 - r)
        } else {
            f64::INFINITY
        }
    }

    /// True when the quantity is still against the scale `scale` (the rule
    /// in the module doc).
    pub fn is_still(&self, tolerance: f64, scale: f64) -> bool {
        self.change.abs() <= ROUND_OFF * scale || self.projected() <= tolerance * scale
    }

    /// How many more windows a geometric decay at the last ratio takes
    /// until the quantity is still against `scale`: the least `k ≥ 0` with
    /// `|Δ_n| r^k / (1 - r) ≤ ε S` (0 when it is still now; `None` when the
    /// changes do not decay).
    pub fn windows_to_still(&self, tolerance: f64, scale: f64) -> Option<f64> {
        if self.is_still(tolerance, scale) {
            return Some(0.0);
        }
        let r = self.ratio();
        if !(r > 0.0 && r < 1.0) {
            return None;
        }
        let k = (self.projected() / (tolerance * scale)).ln() / (1.0 / r).ln();
        Some(k.ceil().max(0.0))
    }

    /// The value a geometric decay at the last ratio tends to,
    /// `value + Δ_n r / (1 - r)` (the value itself when it does not decay).
    pub fn limit(&self) -> f64 {
        let r = self.ratio();
        if r < 1.0 {
            self.value + self.change * r / (1.0 - r)
        } else {
            self.value
        }
    }

    /// The decay time `T = W / ln(1/r)` of the last two windows, s
    /// (`None` when they do not decay).
    pub fn decay_time(&self, window: f64) -> Option<f64> {
        let r = self.ratio();
        (r > 0.0 && r < 1.0).then(|| window / (1.0 / r).ln())
    }
}

/// What the rule has seen so far (kept in checkpoints).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SettleState {
    /// Window boundaries sampled (the start is sample 0).
    pub samples: u64,
    /// The elastic energy at the start, g cm²/s².
    pub start_energy: f64,
    /// The elastic energy at the boundaries.
    pub energy: Track,
    /// The writhe at the boundaries, turns.
    pub writhe: Track,
    /// Boundaries in a row at which both quantities were still.
    pub still_in_a_row: u32,
    /// Boundaries sampled since the rule started (`samples` less those a
    /// resumed run counted as passed).
    #[serde(default)]
    pub observed: u64,
}

/// What a quantity was doing at the last boundary, for a summary (a ratio
/// that is infinite is written as JSON `null`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrackReport {
    /// The change over the last window, as a fraction of the scale.
    pub relative_change: f64,
    /// The ratio of the last two changes.
    pub ratio: f64,
    /// The decay time of the last two windows, s (`None`: not decaying).
    pub decay_time: Option<f64>,
    /// True when the quantity was still (the rule of the module doc).
    pub still: bool,
}

/// The rule's view of the last boundary of a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SettleReport {
    /// The window, s.
    pub window: f64,
    /// The tolerance ε.
    pub tolerance: f64,
    /// Boundaries sampled.
    pub samples: u64,
    /// The elastic energy.
    pub energy: TrackReport,
    /// The writhe.
    pub writhe: TrackReport,
    /// The time at which the rule would call the run at rest if each
    /// quantity went on decaying at its last ratio, s: the last boundary,
    /// the windows the slower quantity needs to be still and the confirming
    /// window (`None` when a quantity does not decay). A forecast from the
    /// last two windows, for a run that reached its cap.
    pub projected_rest: Option<f64>,
}

impl SettleState {
    /// The state at the start of a run whose elastic energy is `energy` and
    /// writhe `writhe`.
    pub fn start(energy: f64, writhe: f64) -> SettleState {
        SettleState {
            samples: 0,
            start_energy: energy,
            energy: Track {
                value: energy,
                ..Track::default()
            },
            writhe: Track {
                value: writhe,
                ..Track::default()
            },
            still_in_a_row: 0,
            observed: 0,
        }
    }

    /// The state of a run that starts the rule at `time` (a run resumed from
    /// a checkpoint that kept no samples): the boundaries already passed
    /// count as sampled, so the next one is the first multiple of `W`
    /// after `time`, as in a run that kept them.
    pub fn start_at(rule: &SettleRule, time: f64, energy: f64, writhe: f64) -> SettleState {
        let passed = (time / rule.window + 1e-6).floor().max(0.0) as u64;
        SettleState {
            samples: passed,
            ..SettleState::start(energy, writhe)
        }
    }

    /// The time of the next boundary, s.
    pub fn next_boundary(&self, rule: &SettleRule) -> f64 {
        (self.samples + 1) as f64 * rule.window
    }

    /// True when a step that reached `time` crossed the next boundary (to
    /// within a millionth of the window, against round-off in the clock).
    pub fn due(&self, rule: &SettleRule, time: f64) -> bool {
        time >= self.next_boundary(rule) - 1e-6 * rule.window
    }

    /// `S_E` when the elastic energy is `e`: `max(E(0), |e|)`.
    fn energy_scale_at(&self, e: f64) -> f64 {
        self.start_energy.abs().max(e.abs())
    }

    /// `S_Wr` when the writhe is `w`: `max(|w|, 1)` turns.
    fn writhe_scale_at(w: f64) -> f64 {
        w.abs().max(1.0)
    }

    fn energy_scale(&self) -> f64 {
        self.energy_scale_at(self.energy.value)
    }

    fn writhe_scale(&self) -> f64 {
        Self::writhe_scale_at(self.writhe.value)
    }

    /// Takes the sample of a boundary: the elastic energy and the writhe
    /// there. Returns true when the run is at rest.
    pub fn observe(&mut self, rule: &SettleRule, energy: f64, writhe: f64) -> bool {
        self.samples += 1;
        self.energy.push(energy);
        self.writhe.push(writhe);
        self.observed += 1;
        // Two changes are needed for a ratio.
        let still = self.observed >= 2
            && self.energy.is_still(rule.tolerance, self.energy_scale())
            && self.writhe.is_still(rule.tolerance, self.writhe_scale());
        self.still_in_a_row = if still { self.still_in_a_row + 1 } else { 0 };
        self.still_in_a_row >= 2
    }

    /// What each quantity was doing at the last boundary.
    pub fn report(&self, rule: &SettleRule) -> SettleReport {
        let track = |t: &Track, scale: f64| TrackReport {
            relative_change: t.change / scale,
            ratio: t.ratio(),
            decay_time: t.decay_time(rule.window),
            still: self.observed >= 2 && t.is_still(rule.tolerance, scale),
        };
        let projected_rest = if self.still_in_a_row >= 2 {
            Some(self.samples as f64 * rule.window)
        } else if self.observed >= 2 {
            // Against the scales the quantities tend to, which the rule
            // will use when they are still.
            let ke = self
                .energy
                .windows_to_still(rule.tolerance, self.energy_scale_at(self.energy.limit()));
            let kw = self
                .writhe
                .windows_to_still(rule.tolerance, Self::writhe_scale_at(self.writhe.limit()));
            ke.zip(kw)
                .map(|(a, b)| (self.samples as f64 + a.max(b) + 1.0) * rule.window)
        } else {
            None
        };
        SettleReport {
            window: rule.window,
            tolerance: rule.tolerance,
            samples: self.samples,
            energy: track(&self.energy, self.energy_scale()),
            writhe: track(&self.writhe, self.writhe_scale()),
            projected_rest,
        }
    }
}

impl SettleReport {
    /// One line: each quantity's last relative change, ratio and decay time.
    pub fn text(&self) -> String {
        let one = |name: &str, t: &TrackReport| {
            format!(
                "{name} {} (last window {:+.2e} of its scale, ratio {}, {})",
                if t.still { "still" } else { "moving" },
                t.relative_change,
                if t.ratio.is_finite() {
                    format!("{:.3}", t.ratio)
                } else {
                    "∞".into()
                },
                match t.decay_time {
                    Some(d) => format!("decay time {d:.3e} s"),
                    None => "not decaying".into(),
                }
            )
        };
        let forecast = match self.projected_rest {
            Some(t) => format!("; at the last ratios, at rest by {t:.4e} s"),
            None => "; no forecast of rest (a quantity is not decaying)".into(),
        };
        format!(
            "window {} s, {} windows: {}; {}{forecast}",
            self.window,
            self.samples,
            one("elastic energy", &self.energy),
            one("writhe", &self.writhe)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULE: SettleRule = SettleRule {
        tolerance: 1e-3,
        window: 2.0,
    };

    /// Feeds `f(t)` = (E, Wr) at the boundaries until the rule says at rest
    /// or `t_max` passes; the time it settled at.
    fn settle_time(f: impl Fn(f64) -> (f64, f64), t_max: f64) -> Option<f64> {
        let (e0, w0) = f(0.0);
        let mut s = SettleState::start(e0, w0);
        while s.next_boundary(&RULE) <= t_max {
            let t = s.next_boundary(&RULE);
            let (e, w) = f(t);
            if s.observe(&RULE, e, w) {
                return Some(t);
            }
        }
        None
    }

    #[test]
    fn an_exponential_decay_settles_once_what_is_left_is_below_the_tolerance() {
        // E = 10 + 90 e^{-t/T}: what is left at t is 90 e^{-t/T}, below
        // ε E(0) = 0.1 from t = T ln 900 on.
        let tau = 20.0;
        let t = settle_time(|t| (10.0 + 90.0 * (-t / tau).exp(), 0.5), 1e4).unwrap();
        let left = 90.0 * (-t / tau).exp();
        assert!(left <= 1e-3 * 100.0, "left {left} at {t}");
        // Not much later than needed: a window and the confirming one.
        let earliest = tau * 900f64.ln();
        assert!(t <= earliest + 3.0 * RULE.window, "{t} vs {earliest}");
        // The report gives the decay time back.
        let mut s = SettleState::start(100.0, 0.0);
        for n in 1..=10 {
            let t = n as f64 * RULE.window;
            s.observe(&RULE, 10.0 + 90.0 * (-t / tau).exp(), 0.0);
        }
        let d = s.report(&RULE).energy.decay_time.unwrap();
        assert!((d / tau - 1.0).abs() < 1e-9, "{d}");
    }

    #[test]
    fn the_forecast_of_a_run_cut_off_by_its_cap_is_when_it_comes_to_rest() {
        // Energy and writhe decaying at two rates: the writhe is the slower.
        let f = |t: f64| {
            (
                10.0 + 90.0 * (-t / 15.0).exp(),
                -2.0 - 1.5 * (-t / 40.0).exp(),
            )
        };
        let rest = settle_time(f, 1e4).unwrap();
        // Cut off at a third of the way: the forecast names the boundary
        // the uncut run settles at.
        let mut s = SettleState::start(f(0.0).0, f(0.0).1);
        while s.next_boundary(&RULE) <= rest / 3.0 {
            let t = s.next_boundary(&RULE);
            let (e, w) = f(t);
            assert!(!s.observe(&RULE, e, w));
        }
        let forecast = s.report(&RULE).projected_rest.unwrap();
        assert_eq!(forecast, rest);
        // At rest, the forecast is the time it came to rest.
        let mut s = SettleState::start(f(0.0).0, f(0.0).1);
        loop {
            let t = s.next_boundary(&RULE);
            let (e, w) = f(t);
            if s.observe(&RULE, e, w) {
                assert_eq!(s.report(&RULE).projected_rest, Some(t));
                break;
            }
        }
        // A steady drift has no forecast.
        let mut s = SettleState::start(17.0, -1.0);
        for n in 1..=10 {
            s.observe(&RULE, 17.0, -1.0 - 1e-4 * n as f64);
        }
        assert_eq!(s.report(&RULE).projected_rest, None);
    }

    #[test]
    fn a_steady_drift_of_the_writhe_never_settles_however_slow() {
        // A coil still tightening by 1e-4 turns a window, a tenth of what ε
        // allows in one window, at constant energy.
        assert_eq!(settle_time(|t| (17.0, -1.0 - 5e-5 * t), 1e5), None);
        // A thousand times slower still: 1e-7 turns a window.
        assert_eq!(settle_time(|t| (17.0, -1.0 - 5e-8 * t), 1e5), None);
        // The same with the energy still decaying slowly.
        assert_eq!(
            settle_time(|t| (17.0 + (-t / 1e3).exp(), -1.0 - 5e-5 * t), 1e5),
            None
        );
    }

    #[test]
    fn a_quantity_that_stopped_moving_is_still_whatever_its_ratio() {
        // Round-off-sized wobble at rest: ratios near 1, changes 1e-14.
        let t = settle_time(
            |t| (5.0 + 1e-14 * (t * 7.3).sin(), 0.2 + 1e-15 * (t * 3.1).cos()),
            100.0,
        );
        // Two changes for the first test, then the confirming boundary.
        assert_eq!(t, Some(3.0 * RULE.window));
    }

    #[test]
    fn a_growing_change_is_not_still() {
        // A buckle growing out of a quiet rod: tiny at first, growing.
        assert_eq!(
            settle_time(
                |t| (1.0 - 1e-9 * (t / 5.0).exp(), 1e-9 * (t / 5.0).exp()),
                60.0
            ),
            None
        );
    }

    #[test]
    fn the_state_round_trips_through_json_exactly() {
        let mut s = SettleState::start(95.3, 0.0);
        s.observe(&RULE, 90.1 / 3.0, -1.0 / 7.0);
        s.observe(&RULE, 80.2 / 3.0, -1.1 / 7.0);
        let text = serde_json::to_string(&s).unwrap();
        let back: SettleState = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
    }
}
