//! When a run is at rest (`time.settle`): the rule, stated once in
//! docs/method.md §7 ("At rest"), and the state it keeps between window
//! boundaries, which a checkpoint carries so that a resumed run settles
//! where the unbroken one would.
//!
//! The rule samples the run at the boundaries of windows of `W` seconds of
//! simulated time (`t = W, 2W, …`). Three of its quantities say what the
//! rod's shape is doing and are blind to a rigid motion of the whole rod:
//!
//! - the elastic energy `E` (the twist still spinning out through the free
//!   ends, a bend still relaxing), scale `S_E = max(E(0), E_n)`, the
//!   elastic energy the run started with (the energy the motion has to
//!   spend);
//! - the writhe `Wr` (a coil still tightening, a loop still turning into a
//!   plectoneme), scale `S_Wr = max(|Wr_n|, 1)` turns;
//! - the shape: the rod's points compared across the window once the
//!   rigid motion of the whole rod is taken away, `Δ_n = min_{R,c} rms_k
//!   |R X_k(t_{n-1}) + c − X_k(t_n)|`, cm ([`shape_change`]), with the
//!   rod's length as its scale, `S_X = L`.
//!
//! With `Δ_n` the change of a quantity over window `n` and `S` its scale,
//! the quantity is **still** when `|Δ_n| ≤ 1e-11 S` (it no longer moves
//! beyond round-off, whatever its last two changes' ratio), or when the
//! changes decay, `r = |Δ_n| / |Δ_{n-1}| < 1`, and the last change with all
//! the changes a geometric decay at that ratio projects after it add up to
//! at most `ε S`: `|Δ_n| / (1 - r) ≤ ε S`. The shape's floor is `ε² S`
//! instead of round-off (a change of `ε² S` a window takes `1/ε` windows
//! to add up to `ε S`); a buckle growing out of a quiet rod is still held
//! by the elastic energy and the writhe, whose floor is round-off.
//!
//! The fourth is the motion that has not yet reached the shape: the
//! kinetic energy `K` (the fluid's on the grid; in creeping flow, which has
//! none, that of the fluid the rod carries, [`carried_kinetic_energy`]).
//! It is **low** when `K_n ≤ f_K max(E_n, ε E(0))` with
//! `f_K` = [`KINETIC_FRACTION`]: a fraction of the rod's elastic energy, or
//! of the energy the other tests still let the rod change by for a rod
//! that has shed all its strain.
//!
//! The run is **at rest** at the second of two boundaries in a row at which
//! the three are still and the kinetic energy low.
//!
//! A rod that drifts or turns as a whole changes neither `E`, `Wr` nor its
//! shape, so a drift keeps a run going only while the fluid
//! carrying it holds energy; a coil that tightens at a steady rate does
//! (`r ≈ 1` projects no end), however slowly it moves. A rod passing the
//! turning point of an oscillation (of its twist, of a helix's radius) has
//! `E` and `Wr` momentarily still, but its shape moves or the fluid still
//! holds the energy of the swing. For a
//! quantity decaying like `e^{-t/T}` the ratio is `r = e^{-W/T}`, so the
//! rule stops once what is left to change is `ε S`, and
//! [`SettleState::report`] gives `T` for each quantity at the end of a run
//! that did not settle.

use glam::DVec3;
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

/// `f_K`: the largest kinetic energy, as a fraction of the elastic energy
/// (or of `ε E(0)` for a rod with no strain left), of a run at rest.
pub const KINETIC_FRACTION: f64 = 0.1;

/// The window `"auto"` picks at viscosity `mu`: `max(1 s, 5 μ·s)`. In a
/// creeping flow every time grows like μ (the twist runs out of the rod in
/// about 6 μ·s, the slowest bend relaxes in about 100 μ·s: docs/method.md
/// §7), and below μ = 0.2 a second resolves the fast transients.
pub fn auto_window(viscosity: f64) -> f64 {
    (5.0 * viscosity).max(1.0)
}

/// The kinetic energy of the fluid a rod carries at its point speeds
/// `velocities`: `½ ρ c² ds Σ |U_k|²`, the fluid of density `density` in
/// the kernel's cross-section `c × c` (`width` c) along each point's
/// segment `ds` (`spacing`), g cm²/s². The settle rule's kinetic energy in
/// creeping flow, which keeps no fluid velocity.
pub fn carried_kinetic_energy(density: f64, width: f64, spacing: f64, velocities: &[DVec3]) -> f64 {
    0.5 * density
        * width
        * width
        * spacing
        * velocities.iter().map(|u| u.length_squared()).sum::<f64>()
}

/// What the rule samples at a boundary (and at the start).
#[derive(Clone, Copy, Debug)]
pub struct Sample<'a> {
    /// The elastic energy, g cm²/s².
    pub elastic: f64,
    /// The writhe, turns.
    pub writhe: f64,
    /// The rod's points, cm.
    pub points: &'a [DVec3],
    /// The kinetic energy, g cm²/s².
    pub kinetic: f64,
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
        self.push_change(value, value - self.value);
    }

    /// A new value whose change from the last is measured otherwise (the
    /// shape's: a distance between two shapes, not a difference of values).
    fn push_change(&mut self, value: f64, change: f64) {
        self.previous_change = self.change;
        self.change = change;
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
    /// in the module doc, with the floor of round-off).
    pub fn is_still(&self, tolerance: f64, scale: f64) -> bool {
        self.is_still_above(tolerance, scale, ROUND_OFF)
    }

    /// [`Track::is_still`] with the floor `floor S` in place of round-off.
    pub fn is_still_above(&self, tolerance: f64, scale: f64, floor: f64) -> bool {
        self.change.abs() <= floor * scale || self.projected() <= tolerance * scale
    }

    /// How many more windows a geometric decay at the last ratio takes
    /// until the quantity is still against `scale`: the least `k ≥ 0` with
    /// `|Δ_n| r^k / (1 - r) ≤ ε S` (0 when it is still now; `None` when the
    /// changes do not decay).
    pub fn windows_to_still(&self, tolerance: f64, scale: f64) -> Option<f64> {
        self.windows_to_still_above(tolerance, scale, ROUND_OFF)
    }

    /// [`Track::windows_to_still`] with the floor `floor S`: the least `k`
    /// at which either the projection or the change itself is below its
    /// bound.
    pub fn windows_to_still_above(&self, tolerance: f64, scale: f64, floor: f64) -> Option<f64> {
        if self.is_still_above(tolerance, scale, floor) {
            return Some(0.0);
        }
        let r = self.ratio();
        if !(r > 0.0 && r < 1.0) {
            return None;
        }
        let windows = |over: f64| over.ln() / (1.0 / r).ln();
        let k = windows(self.projected() / (tolerance * scale))
            .min(windows(self.change.abs() / (floor * scale)));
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

    /// `value_n / value_{n-1}` (a kinetic energy's decay over the last
    /// window; infinite when the value before was 0 and this one is not).
    fn value_ratio(&self) -> f64 {
        let before = self.value - self.change;
        if self.value == 0.0 {
            0.0
        } else if before == 0.0 {
            f64::INFINITY
        } else {
            (self.value / before).abs()
        }
    }
}

/// What the rule has seen so far (kept in checkpoints).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SettleState {
    /// Window boundaries sampled (the start is sample 0).
    pub samples: u64,
    /// The elastic energy at the start, g cm²/s².
    pub start_energy: f64,
    /// The elastic energy at the boundaries.
    pub energy: Track,
    /// The writhe at the boundaries, turns.
    pub writhe: Track,
    /// The shape at the boundaries: the change over the window is
    /// [`shape_change`], cm (the value is not used).
    #[serde(default)]
    pub shape: Track,
    /// The rod's points at the last boundary, the reference of the next
    /// window's change, cm (empty in a state kept by a rule that did not
    /// watch the shape).
    #[serde(default)]
    pub points: Vec<[f64; 3]>,
    /// `S_X = L`, the rod's length, cm.
    #[serde(default)]
    pub length: f64,
    /// The kinetic energy at the boundaries, g cm²/s².
    #[serde(default)]
    pub kinetic: Track,
    /// Boundaries in a row at which the run was still.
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

/// What the kinetic energy was doing at the last boundary.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct KineticReport {
    /// The kinetic energy, g cm²/s².
    pub energy: f64,
    /// The largest a run at rest may have, `f_K max(E_n, ε E(0))`,
    /// g cm²/s².
    pub bound: f64,
    /// Its ratio over the last window, `K_n / K_{n-1}`.
    pub ratio: f64,
    /// Its decay time over the last window, s (`None`: not decaying).
    pub decay_time: Option<f64>,
    /// True when it was at most the bound.
    pub low: bool,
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
    /// The shape (the distances between the rod's points).
    pub shape: TrackReport,
    /// The kinetic energy.
    pub kinetic: KineticReport,
    /// The time at which the rule would call the run at rest if each
    /// quantity went on decaying at its last ratio, s: the last boundary,
    /// the windows the slowest quantity needs (to be still; the kinetic
    /// energy, to fall to its bound) and the confirming window (`None` when
    /// a quantity that is not yet there does not decay). A forecast from
    /// the last two windows, for a run that reached its cap.
    pub projected_rest: Option<f64>,
}

/// The change of shape between the points `x` and the kept points `y`:
/// the root-mean-square distance between them once the rigid motion that
/// brings `y` closest to `x` is taken away,
/// `min_{R, c} rms_k |R y_k + c − x_k|`, cm (the least-squares
/// superposition; zero for any drift and turn of the same shape, to
/// round-off).
pub fn shape_change(x: &[DVec3], y: &[[f64; 3]]) -> f64 {
    let m = x.len().min(y.len());
    if m == 0 {
        return 0.0;
    }
    let inv = 1.0 / m as f64;
    let cx = x[..m].iter().copied().sum::<DVec3>() * inv;
    let cy = y[..m].iter().map(|p| DVec3::from_array(*p)).sum::<DVec3>() * inv;
    // Horn's quaternion of the rotation taking y to x: the eigenvector of
    // the largest eigenvalue of the 4×4 matrix built from the correlation
    // S = Σ (y_k − ȳ)(x_k − x̄)ᵀ.
    let mut s = [[0.0; 3]; 3];
    for (p, q) in y[..m].iter().zip(&x[..m]) {
        let (a, b) = (
            (DVec3::from_array(*p) - cy).to_array(),
            (*q - cx).to_array(),
        );
        for (row, ai) in s.iter_mut().zip(a) {
            for (sij, bj) in row.iter_mut().zip(b) {
                *sij += ai * bj;
            }
        }
    }
    let [[xx, xy, xz], [yx, yy, yz], [zx, zy, zz]] = s;
    let n = [
        [xx + yy + zz, yz - zy, zx - xz, xy - yx],
        [yz - zy, xx - yy - zz, xy + yx, zx + xz],
        [zx - xz, xy + yx, -xx + yy - zz, yz + zy],
        [xy - yx, zx + xz, yz + zy, -xx - yy + zz],
    ];
    let (values, vectors) = symmetric_eigen_4(n);
    let k = (0..4)
        .max_by(|&i, &j| values[i].total_cmp(&values[j]))
        .unwrap_or(0);
    let q = glam::DQuat::from_xyzw(vectors[1][k], vectors[2][k], vectors[3][k], vectors[0][k])
        .normalize();
    let sum: f64 = y[..m]
        .iter()
        .zip(&x[..m])
        .map(|(p, q_)| (q * (DVec3::from_array(*p) - cy) - (*q_ - cx)).length_squared())
        .sum();
    (sum * inv).sqrt()
}

/// The eigenvalues of a symmetric 4×4 matrix and its eigenvectors (the
/// columns of the second), by cyclic Jacobi rotations.
fn symmetric_eigen_4(mut a: [[f64; 4]; 4]) -> ([f64; 4], [[f64; 4]; 4]) {
    let mut v = [[0.0; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _ in 0..50 {
        let off: f64 = (0..4)
            .flat_map(|p| (p + 1..4).map(move |q| (p, q)))
            .map(|(p, q)| a[p][q] * a[p][q])
            .sum();
        let diagonal: f64 = (0..4).map(|i| a[i][i] * a[i][i]).sum();
        if off <= 1e-32 * diagonal {
            break;
        }
        for p in 0..4 {
            for q in p + 1..4 {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = if theta == 0.0 {
                    1.0
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (kp, kq) = (row[p], row[q]);
                    row[p] = c * kp - s * kq;
                    row[q] = s * kp + c * kq;
                }
                // Rows p and q (p < q) side by side.
                let (upper, lower) = a.split_at_mut(q);
                for (x, y) in upper[p].iter_mut().zip(lower[0].iter_mut()) {
                    let (pk, qk) = (*x, *y);
                    *x = c * pk - s * qk;
                    *y = s * pk + c * qk;
                }
                for row in v.iter_mut() {
                    let (kp, kq) = (row[p], row[q]);
                    row[p] = c * kp - s * kq;
                    row[q] = s * kp + c * kq;
                }
            }
        }
    }
    ([a[0][0], a[1][1], a[2][2], a[3][3]], v)
}

impl SettleState {
    /// The state at the start of a run in the state `sample`, of a rod of
    /// length `length`, cm.
    pub fn start(sample: &Sample, length: f64) -> SettleState {
        SettleState {
            samples: 0,
            start_energy: sample.elastic,
            energy: Track {
                value: sample.elastic,
                ..Track::default()
            },
            writhe: Track {
                value: sample.writhe,
                ..Track::default()
            },
            shape: Track::default(),
            points: sample.points.iter().map(|x| x.to_array()).collect(),
            length,
            kinetic: Track {
                value: sample.kinetic,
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
    pub fn start_at(rule: &SettleRule, time: f64, sample: &Sample, length: f64) -> SettleState {
        let passed = (time / rule.window + 1e-6).floor().max(0.0) as u64;
        SettleState {
            samples: passed,
            ..SettleState::start(sample, length)
        }
    }

    /// True when this state (read from a checkpoint) goes on against a rod
    /// of the points `points`: it keeps as many. A state kept by a rule
    /// that did not watch the shape keeps none, and a resumed run starts the
    /// rule afresh ([`SettleState::start_at`]).
    pub fn carries(&self, points: &[DVec3]) -> bool {
        !self.points.is_empty() && self.points.len() == points.len()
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

    /// `S_X = L`.
    fn shape_scale(&self) -> f64 {
        self.length
    }

    /// The shape's floor, `ε²` (never below round-off).
    fn shape_floor(rule: &SettleRule) -> f64 {
        (rule.tolerance * rule.tolerance).max(ROUND_OFF)
    }

    /// The kinetic energy's bound when the elastic energy is `e`:
    /// `f_K max(|e|, ε E(0))`.
    fn kinetic_bound_at(&self, rule: &SettleRule, e: f64) -> f64 {
        KINETIC_FRACTION * e.abs().max(rule.tolerance * self.start_energy.abs())
    }

    fn kinetic_low(&self, rule: &SettleRule) -> bool {
        self.kinetic.value <= self.kinetic_bound_at(rule, self.energy.value)
    }

    /// How many more windows the kinetic energy, decaying at its last
    /// ratio, takes to fall to `bound` (0 when it is there; `None` when it
    /// does not decay).
    fn kinetic_windows_to(&self, bound: f64) -> Option<f64> {
        if self.kinetic.value <= bound {
            return Some(0.0);
        }
        let r = self.kinetic.value_ratio();
        if !(r > 0.0 && r < 1.0) {
            return None;
        }
        let k = (self.kinetic.value / bound).ln() / (1.0 / r).ln();
        Some(k.ceil().max(0.0))
    }

    /// True when, at the last boundary, the elastic energy, the writhe and
    /// the shape were still and the kinetic energy low.
    fn still(&self, rule: &SettleRule) -> bool {
        self.observed >= 2
            && self.energy.is_still(rule.tolerance, self.energy_scale())
            && self.writhe.is_still(rule.tolerance, self.writhe_scale())
            && self.shape.is_still_above(
                rule.tolerance,
                self.shape_scale(),
                Self::shape_floor(rule),
            )
            && self.kinetic_low(rule)
    }

    /// Takes the sample of a boundary. Returns true when the run is at
    /// rest. Allocates nothing: the points are copied into the kept ones.
    pub fn observe(&mut self, rule: &SettleRule, sample: &Sample) -> bool {
        self.samples += 1;
        self.energy.push(sample.elastic);
        self.writhe.push(sample.writhe);
        let change = shape_change(sample.points, &self.points);
        self.shape.push_change(0.0, change);
        for (kept, x) in self.points.iter_mut().zip(sample.points) {
            *kept = x.to_array();
        }
        self.kinetic.push(sample.kinetic);
        self.observed += 1;
        self.still_in_a_row = if self.still(rule) {
            self.still_in_a_row + 1
        } else {
            0
        };
        self.still_in_a_row >= 2
    }

    /// What each quantity was doing at the last boundary.
    pub fn report(&self, rule: &SettleRule) -> SettleReport {
        let track = |t: &Track, scale: f64, floor: f64| TrackReport {
            relative_change: t.change / scale,
            ratio: t.ratio(),
            decay_time: t.decay_time(rule.window),
            still: self.observed >= 2 && t.is_still_above(rule.tolerance, scale, floor),
        };
        let k_ratio = self.kinetic.value_ratio();
        let kinetic = KineticReport {
            energy: self.kinetic.value,
            bound: self.kinetic_bound_at(rule, self.energy.value),
            ratio: k_ratio,
            decay_time: (k_ratio > 0.0 && k_ratio < 1.0)
                .then(|| rule.window / (1.0 / k_ratio).ln()),
            low: self.kinetic_low(rule),
        };
        let projected_rest = if self.still_in_a_row >= 2 {
            Some(self.samples as f64 * rule.window)
        } else if self.observed >= 2 {
            // Against the scales the quantities tend to, which the rule
            // will use when they are still.
            let e_limit = self.energy.limit();
            let windows = [
                self.energy
                    .windows_to_still(rule.tolerance, self.energy_scale_at(e_limit)),
                self.writhe
                    .windows_to_still(rule.tolerance, Self::writhe_scale_at(self.writhe.limit())),
                self.shape.windows_to_still_above(
                    rule.tolerance,
                    self.shape_scale(),
                    Self::shape_floor(rule),
                ),
                self.kinetic_windows_to(self.kinetic_bound_at(rule, e_limit)),
            ];
            windows
                .iter()
                .try_fold(0.0f64, |most, k| k.map(|k| most.max(k)))
                .map(|k| (self.samples as f64 + k + 1.0) * rule.window)
        } else {
            None
        };
        SettleReport {
            window: rule.window,
            tolerance: rule.tolerance,
            samples: self.samples,
            energy: track(&self.energy, self.energy_scale(), ROUND_OFF),
            writhe: track(&self.writhe, self.writhe_scale(), ROUND_OFF),
            shape: track(&self.shape, self.shape_scale(), Self::shape_floor(rule)),
            kinetic,
            projected_rest,
        }
    }
}

impl SettleReport {
    /// One line: each quantity's last relative change, ratio and decay
    /// time, the kinetic energy against its bound, and the forecast.
    pub fn text(&self) -> String {
        let ratio = |r: f64| {
            if r.is_finite() {
                format!("{r:.3}")
            } else {
                "∞".into()
            }
        };
        let decay = |d: Option<f64>| match d {
            Some(d) => format!("decay time {d:.3e} s"),
            None => "not decaying".into(),
        };
        let one = |name: &str, t: &TrackReport| {
            format!(
                "{name} {} (last window {:+.2e} of its scale, ratio {}, {})",
                if t.still { "still" } else { "moving" },
                t.relative_change,
                ratio(t.ratio),
                decay(t.decay_time)
            )
        };
        let k = &self.kinetic;
        let kinetic = format!(
            "kinetic energy {} ({:.3e} g cm²/s² against a bound of {:.3e}, ratio {}, {})",
            if k.low { "low" } else { "high" },
            k.energy,
            k.bound,
            ratio(k.ratio),
            decay(k.decay_time)
        );
        let forecast = match self.projected_rest {
            Some(t) => format!("; at the last ratios, at rest by {t:.4e} s"),
            None => "; no forecast of rest (a quantity is not decaying)".into(),
        };
        format!(
            "window {} s, {} windows: {}; {}; {}; {kinetic}{forecast}",
            self.window,
            self.samples,
            one("elastic energy", &self.energy),
            one("writhe", &self.writhe),
            one("shape", &self.shape)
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

    /// The length of the rods fed to the rule, cm.
    const LENGTH: f64 = 3.0;

    /// Points that do not move (the shape still from the start): a
    /// straight rod of four points, 1 cm apart.
    const STILL: &[DVec3] = &[
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(2.0, 0.0, 0.0),
        DVec3::new(3.0, 0.0, 0.0),
    ];

    /// A sample of `(E, Wr)` with a shape that does not move and no
    /// kinetic energy.
    fn at(e: f64, w: f64) -> Sample<'static> {
        Sample {
            elastic: e,
            writhe: w,
            points: STILL,
            kinetic: 0.0,
        }
    }

    /// The sample of points `x` and `(E, Wr, K)`.
    fn sample(x: &[DVec3], (e, w, k): (f64, f64, f64)) -> Sample<'_> {
        Sample {
            elastic: e,
            writhe: w,
            points: x,
            kinetic: k,
        }
    }

    /// Feeds the samples `f(t, points)` at the boundaries until the rule
    /// says at rest or `t_max` passes; the time it settled at. `f` moves
    /// the points and returns `(E, Wr, K)`.
    fn settle_time_with(
        f: impl Fn(f64, &mut Vec<DVec3>) -> (f64, f64, f64),
        t_max: f64,
    ) -> Option<f64> {
        let mut x = STILL.to_vec();
        let v0 = f(0.0, &mut x);
        let mut s = SettleState::start(&sample(&x, v0), LENGTH);
        while s.next_boundary(&RULE) <= t_max {
            let t = s.next_boundary(&RULE);
            let v = f(t, &mut x);
            if s.observe(&RULE, &sample(&x, v)) {
                return Some(t);
            }
        }
        None
    }

    /// [`settle_time_with`] for `f(t)` = (E, Wr), the shape still and no
    /// kinetic energy.
    fn settle_time(f: impl Fn(f64) -> (f64, f64), t_max: f64) -> Option<f64> {
        settle_time_with(
            |t, _| {
                let (e, w) = f(t);
                (e, w, 0.0)
            },
            t_max,
        )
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
        let mut s = SettleState::start(&at(100.0, 0.0), LENGTH);
        for n in 1..=10 {
            let t = n as f64 * RULE.window;
            s.observe(&RULE, &at(10.0 + 90.0 * (-t / tau).exp(), 0.0));
        }
        let d = s.report(&RULE).energy.decay_time.unwrap();
        assert!((d / tau - 1.0).abs() < 1e-9, "{d}");
    }

    #[test]
    fn the_forecast_of_a_run_cut_off_by_its_cap_is_when_it_comes_to_rest() {
        // Energy, writhe, shape and kinetic energy decaying at four rates:
        // each of the last three in turn is the slowest. The rod's last
        // point moves along its line, so every distance to it changes by
        // the same geometric decay.
        for (t_wr, t_shape, t_k) in [(40.0, 10.0, 5.0), (10.0, 45.0, 5.0), (10.0, 5.0, 30.0)] {
            let f = move |t: f64, x: &mut Vec<DVec3>| {
                x[3].x = 3.0 + 2.0 * (-t / t_shape).exp();
                (
                    10.0 + 90.0 * (-t / 15.0).exp(),
                    -2.0 - 1.5 * (-t / t_wr).exp(),
                    40.0 * (-t / t_k).exp(),
                )
            };
            let rest = settle_time_with(f, 1e4).unwrap();
            // Cut off at a third of the way: the forecast names the
            // boundary the uncut run settles at.
            let mut x = STILL.to_vec();
            let v0 = f(0.0, &mut x);
            let mut s = SettleState::start(&sample(&x, v0), LENGTH);
            while s.next_boundary(&RULE) <= rest / 3.0 {
                let t = s.next_boundary(&RULE);
                let v = f(t, &mut x);
                assert!(!s.observe(&RULE, &sample(&x, v)));
            }
            let forecast = s.report(&RULE).projected_rest.unwrap();
            assert_eq!(forecast, rest, "{t_wr} {t_shape} {t_k}");
        }
        // At rest, the forecast is the time it came to rest.
        let f = |t: f64| {
            (
                10.0 + 90.0 * (-t / 15.0).exp(),
                -2.0 - 1.5 * (-t / 40.0).exp(),
            )
        };
        let mut s = SettleState::start(&at(f(0.0).0, f(0.0).1), LENGTH);
        loop {
            let t = s.next_boundary(&RULE);
            let (e, w) = f(t);
            if s.observe(&RULE, &at(e, w)) {
                assert_eq!(s.report(&RULE).projected_rest, Some(t));
                break;
            }
        }
        // A steady drift has no forecast.
        let mut s = SettleState::start(&at(17.0, -1.0), LENGTH);
        for n in 1..=10 {
            s.observe(&RULE, &at(17.0, -1.0 - 1e-4 * n as f64));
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
    fn a_shape_that_changes_at_constant_energy_and_writhe_does_not_settle() {
        // The rod's end swinging to and fro along its line, 0.1 cm at most,
        // while the energy and the writhe stay put.
        let swinging = |t: f64, x: &mut Vec<DVec3>| {
            x[3].x = 3.0 + 0.1 * (0.3 * t).sin();
            (17.0, -1.0, 0.0)
        };
        assert_eq!(settle_time_with(swinging, 1e4), None);
        // Without the shape in the rule it would have been at rest at the
        // third boundary.
        assert_eq!(settle_time(|_| (17.0, -1.0), 1e4), Some(3.0 * RULE.window));
        // A change that decays geometrically settles once what is left of it
        // is below ε L.
        let left = |t: f64| (-t / 25.0).exp();
        let relaxing = |t: f64, x: &mut Vec<DVec3>| {
            x[3].x = 3.0 + left(t);
            (17.0, -1.0, 0.0)
        };
        let t = settle_time_with(relaxing, 1e4).unwrap();
        // The projection at a boundary is what was left a window before
        // (as the rms distance of the superposed points, 0.433 of the end's
        // move), so the rule is still from the first boundary a window after
        // it fell below ε L, and at rest at the next.
        let rms = |d: f64| d * 0.1875f64.sqrt();
        assert!(rms(left(t - 2.0 * RULE.window)) <= 1e-3 * LENGTH, "{t}");
        assert!(rms(left(t - 3.0 * RULE.window)) > 1e-3 * LENGTH, "{t}");
        // A wobble of less than ε² L a window with no steady ratio is still.
        let wobble = |t: f64, x: &mut Vec<DVec3>| {
            x[3].x = 3.0 + 1e-6 * (1.7 * t).sin();
            (17.0, -1.0, 0.0)
        };
        assert_eq!(settle_time_with(wobble, 1e4), Some(3.0 * RULE.window));
    }

    #[test]
    fn the_change_of_shape_is_blind_to_a_rigid_motion() {
        let helix: Vec<DVec3> = (0..40)
            .map(|k| {
                let s = k as f64 * 0.15;
                DVec3::new(0.3 * (2.0 * s).cos(), 0.3 * (2.0 * s).sin(), 0.4 * s)
            })
            .collect();
        let keep = |x: &[DVec3]| x.iter().map(|p| p.to_array()).collect::<Vec<_>>();
        let turn = glam::DQuat::from_scaled_axis(DVec3::new(0.3, -1.2, 0.7));
        let moved: Vec<DVec3> = helix
            .iter()
            .map(|p| turn * *p + DVec3::new(5.0, -2.0, 1.0))
            .collect();
        let d = shape_change(&moved, &keep(&helix));
        assert!(d < 1e-14, "{d}");
        // A change of radius is seen at its size: every point moves out by
        // 1 % of the 0.3 cm radius.
        let wider: Vec<DVec3> = helix
            .iter()
            .map(|p| DVec3::new(p.x * 1.01, p.y * 1.01, p.z))
            .collect();
        let d = shape_change(&wider, &keep(&helix));
        assert!((d / 3e-3 - 1.0).abs() < 0.05, "{d}");
        // So is a bend of a straight rod, to first order in its sagitta.
        let straight: Vec<DVec3> = (0..40)
            .map(|k| DVec3::new(0.15 * k as f64, 0.0, 0.0))
            .collect();
        let bent: Vec<DVec3> = straight
            .iter()
            .map(|p| *p + DVec3::new(0.0, 1e-3 * (std::f64::consts::PI * p.x / 5.85).sin(), 0.0))
            .collect();
        let d = shape_change(&bent, &keep(&straight));
        assert!(d > 1e-4 && d < 1e-3, "{d}");
    }

    #[test]
    fn a_run_is_not_at_rest_while_the_fluid_holds_energy() {
        // Shape, energy and writhe all still, the fluid's kinetic energy
        // decaying from 5 with T = 30 s: at rest once it is below
        // f_K max(E, ε E(0)) = 0.1 × 0.2.
        let e = 0.2;
        let k = |t: f64| 5.0 * (-t / 30.0).exp();
        let t = settle_time_with(|t, _| (e, 0.3, k(t)), 1e4).unwrap();
        let bound = KINETIC_FRACTION * e;
        assert!(k(t) <= bound && k(t - RULE.window) <= bound, "{t}");
        assert!(k(t - 2.0 * RULE.window) > bound, "{t}");
        // A rod with no strain left: the bound is f_K ε E(0).
        let t =
            settle_time_with(|t, _| (if t == 0.0 { 50.0 } else { 0.0 }, 0.0, k(t)), 1e5).unwrap();
        assert!(k(t) <= KINETIC_FRACTION * 1e-3 * 50.0, "{t}");
        assert!(
            k(t - 2.0 * RULE.window) > KINETIC_FRACTION * 1e-3 * 50.0,
            "{t}"
        );
        // Kinetic energy that does not decay: never at rest, no forecast.
        let mut s = SettleState::start(&at(1.0, 0.0), LENGTH);
        for _ in 0..10 {
            let mut x = at(1.0, 0.0);
            x.kinetic = 1.0;
            assert!(!s.observe(&RULE, &x));
        }
        let r = s.report(&RULE);
        assert!(!r.kinetic.low && r.projected_rest.is_none(), "{r:?}");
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
        let points = [
            DVec3::new(0.1 + 0.2, -1.0 / 3.0, 1e-300),
            DVec3::splat(std::f64::consts::PI),
        ];
        let at = |e: f64, w: f64| Sample {
            elastic: e,
            writhe: w,
            points: &points,
            kinetic: e / 11.0,
        };
        let mut s = SettleState::start(&at(95.3, 0.0), LENGTH);
        s.observe(&RULE, &at(90.1 / 3.0, -1.0 / 7.0));
        s.observe(&RULE, &at(80.2 / 3.0, -1.1 / 7.0));
        let text = serde_json::to_string(&s).unwrap();
        let back: SettleState = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
        assert!(back.carries(&points) && !back.carries(&points[..1]));
        // A state kept by a rule that watched the energy and the writhe
        // alone reads, and is not carried on.
        let old = r#"{"samples":3,"start_energy":95.3,"energy":{"value":1.0,"change":0.0,"previous_change":0.0},"writhe":{"value":0.0,"change":0.0,"previous_change":0.0},"still_in_a_row":1,"observed":3}"#;
        let old: SettleState = serde_json::from_str(old).unwrap();
        assert!(!old.carries(&points));
    }
}
