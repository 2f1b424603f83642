//! `ibrod inspect --motion`: what a recorded run still does, frame to
//! frame: the elastic energy and its parts, the twist and the writhe, and
//! the rod's motion split into a rigid drift and turn and a change of shape
//! (docs/method.md §7, "At rest"); with the decay time of each quantity over
//! the end of the run, in seconds and in units of μ.

use super::recording::Recording;
use crate::diagnostics::{rigid_motion, writhe, writhe_closed};
use crate::record::schema::Quantity;
use glam::DVec3;
use std::fmt::Write as _;

/// A named column of the motion table and how to read it from a row.
type Column = (&'static str, fn(&MotionRow) -> f64);

/// One interval between two recorded states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionRow {
    /// The later state's time, s.
    pub time: f64,
    /// Elastic energy, g cm²/s².
    pub elastic: f64,
    /// Bending energy.
    pub bend: f64,
    /// Twist energy.
    pub twist_energy: f64,
    /// Twist, turns.
    pub twist: f64,
    /// Writhe, turns (exact, from the recorded points).
    pub writhe: f64,
    /// Speed of the centroid over the interval, cm/s.
    pub drift_speed: f64,
    /// Angular speed of the rod turning as a whole, rad/s.
    pub turn_rate: f64,
    /// Largest point speed once the rigid motion is taken away, cm/s.
    pub deformation_speed: f64,
}

/// The rows of `rec`: one for each pair of consecutive geometry frames
/// whose states have a scalar row (the energies and twist at that step);
/// point velocities are the frames' differences over their interval.
pub fn motion_rows(rec: &Recording) -> Vec<MotionRow> {
    let mut out = Vec::new();
    for pair in rec.geometry.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let dt = b.time - a.time;
        if dt <= 0.0 || a.positions.len() != b.positions.len() {
            continue;
        }
        let Some(row) = rec.scalar_row(b.step) else {
            continue;
        };
        let get = |q: Quantity| row.get(q).unwrap_or(f64::NAN);
        let u: Vec<DVec3> = a
            .positions
            .iter()
            .zip(&b.positions)
            .map(|(p, q)| (*q - *p) / dt)
            .collect();
        let mid: Vec<DVec3> = a
            .positions
            .iter()
            .zip(&b.positions)
            .map(|(p, q)| 0.5 * (*p + *q))
            .collect();
        let m = rigid_motion(&mid, &u);
        out.push(MotionRow {
            time: b.time,
            elastic: get(Quantity::EnergyElastic),
            bend: get(Quantity::EnergyBend),
            twist_energy: get(Quantity::EnergyTwist),
            twist: get(Quantity::Twist),
            writhe: if rec.facts.closed {
                writhe_closed(&b.positions)
            } else {
                writhe(&b.positions)
            },
            drift_speed: m.velocity.length(),
            turn_rate: m.spin.length(),
            deformation_speed: m.deformation_speed,
        });
    }
    out
}

/// The decay of one quantity over the end of a run, from three samples a
/// time `D` apart: `q(t) ≈ q∞ + A e^{-t/T}`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decay {
    /// The decay time T, s (`None`: the last two changes do not shrink).
    pub time: Option<f64>,
    /// The value the decay tends to, `q3 + (q3 − q2) r/(1 − r)`.
    pub limit: Option<f64>,
    /// The last value.
    pub last: f64,
    /// The change over the last interval D.
    pub last_change: f64,
}

/// The decay of `q` sampled at the three (time, value) points, equally
/// spaced.
pub fn decay(samples: [(f64, f64); 3]) -> Decay {
    let [(t1, q1), (_, q2), (t3, q3)] = samples;
    let d = 0.5 * (t3 - t1);
    let (c1, c2) = (q2 - q1, q3 - q2);
    let r = c2 / c1;
    let decaying = c1 != 0.0 && r > 0.0 && r < 1.0;
    Decay {
        time: decaying.then(|| d / (1.0 / r).ln()),
        limit: decaying.then(|| q3 + c2 * r / (1.0 - r)),
        last: q3,
        last_change: c2,
    }
}

/// A decay time `t` in seconds and, with the viscosity `mu` known, in
/// units of μ·s (`t / mu`: every time of a creeping rod grows like μ).
fn decay_time_text(t: f64, mu: Option<f64>) -> String {
    match mu {
        Some(m) => format!("{t:.4e} s = {:.1} μ·s", t / m),
        None => format!("{t:.4e} s"),
    }
}

/// The text of `ibrod inspect FILE --motion N`: `n` rows spread evenly over
/// the run and the decay of each quantity over its last half (samples at
/// the half, three quarters and the end), in seconds and in units of the
/// viscosity `mu` when it is known.
pub fn motion_text(rec: &Recording, n: usize, mu: Option<f64>) -> String {
    let rows = motion_rows(rec);
    let mut out = String::new();
    if rows.len() < 3 {
        let _ = writeln!(
            out,
            "motion: the recording has {} pairs of geometry frames with scalars; need 3 or more",
            rows.len()
        );
        return out;
    }
    let _ = writeln!(
        out,
        "motion of {} ({} intervals between recorded states; speeds from the differences of consecutive states)",
        rec.path.display(),
        rows.len()
    );
    let _ = writeln!(
        out,
        "{:>11}  {:>11}  {:>10}  {:>10}  {:>9}  {:>9}  {:>10}  {:>10}  {:>10}",
        "t s",
        "E_elastic",
        "E_bend",
        "E_twist",
        "Tw turns",
        "Wr turns",
        "drift cm/s",
        "turn rad/s",
        "shape cm/s"
    );
    let n = n.clamp(2, rows.len());
    for i in 0..n {
        let r = &rows[i * (rows.len() - 1) / (n - 1)];
        let _ = writeln!(
            out,
            "{:>11.4}  {:>11.5e}  {:>10.4e}  {:>10.4e}  {:>9.4}  {:>9.4}  {:>10.3e}  {:>10.3e}  {:>10.3e}",
            r.time,
            r.elastic,
            r.bend,
            r.twist_energy,
            r.twist,
            r.writhe,
            r.drift_speed,
            r.turn_rate,
            r.deformation_speed
        );
    }
    // Three samples: at the middle of the run, three quarters, the end.
    let (t0, t_end) = (rows[0].time, rows[rows.len() - 1].time);
    let at = |t: f64| {
        rows.iter()
            .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
            .copied()
            .unwrap_or(rows[0])
    };
    let picks = [
        at(t0 + 0.5 * (t_end - t0)),
        at(t0 + 0.75 * (t_end - t0)),
        rows[rows.len() - 1],
    ];
    let _ = writeln!(
        out,
        "decay over the last half (samples at t = {:.4}, {:.4}, {:.4} s): q(t) = q_inf + A exp(-t/T)",
        picks[0].time, picks[1].time, picks[2].time
    );
    let quantities: [Column; 7] = [
        ("E_elastic", |r| r.elastic),
        ("E_bend", |r| r.bend),
        ("E_twist", |r| r.twist_energy),
        ("Tw", |r| r.twist),
        ("Wr", |r| r.writhe),
        ("drift speed", |r| r.drift_speed),
        ("shape speed", |r| r.deformation_speed),
    ];
    for (name, q) in quantities {
        let d = decay([
            (picks[0].time, q(&picks[0])),
            (picks[1].time, q(&picks[1])),
            (picks[2].time, q(&picks[2])),
        ]);
        let line = match (d.time, d.limit) {
            (Some(t), Some(lim)) => format!(
                "T = {}, tends to {lim:.6e}, {:.2e} of the way left",
                decay_time_text(t, mu),
                ((d.last - lim) / lim.abs().max(f64::MIN_POSITIVE)).abs()
            ),
            _ => "not decaying over the last half".to_string(),
        };
        let _ = writeln!(
            out,
            "  {name:<12} last {:>12.6e}, last quarter's change {:>+10.3e}: {line}",
            d.last, d.last_change
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_decay_of_an_exponential_is_found_from_three_samples() {
        let f = |t: f64| 3.0 + 2.0 * (-t / 40.0).exp();
        let d = decay([(100.0, f(100.0)), (150.0, f(150.0)), (200.0, f(200.0))]);
        assert!((d.time.unwrap() - 40.0).abs() < 1e-9);
        assert!((d.limit.unwrap() - 3.0).abs() < 1e-12);
        // A steady drift does not decay.
        let d = decay([(0.0, 1.0), (1.0, 2.0), (2.0, 3.0)]);
        assert_eq!(d.time, None);
    }

    #[test]
    fn a_decay_time_is_given_in_seconds_and_in_units_of_mu_s() {
        assert_eq!(decay_time_text(513.84, None), "5.1384e2 s");
        assert_eq!(
            decay_time_text(5138.4, Some(10.0)),
            "5.1384e3 s = 513.8 μ·s"
        );
    }
}
