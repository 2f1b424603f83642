//! `ibrod plot-sweep`: a sweep's results (JSON lines, [`super::sweep`]) as
//! lines of points, one line for each value of a group key, with the
//! helix theory of the paper's eq. 23 beside them. The picture itself is
//! drawn by [`plot_sweep`] with the plotting of [`crate::render`].

use super::results::read_results;
use super::sweep::SweepRecord;
use crate::error::StudyError;
use crate::render::{group_style, plot_lines, Axes, Image, Series};
use std::path::Path;

/// The theory curves of a helix of curvature κ and twist τ (paper eq. 23).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Theory {
    /// Radius `κ / (κ² + τ²)`.
    Radius,
    /// Pitch (rise per radian) `τ / (κ² + τ²)`.
    Pitch,
}

impl Theory {
    /// `radius` or `pitch`; anything else is refused, naming `--theory`.
    pub fn parse(s: &str) -> Result<Theory, StudyError> {
        match s {
            "radius" => Ok(Theory::Radius),
            "pitch" => Ok(Theory::Pitch),
            _ => Err(bad("--theory", s, "must be radius or pitch")),
        }
    }

    /// The curve's value at curvature `kappa` and twist `tau`.
    pub fn at(self, kappa: f64, tau: f64) -> f64 {
        let d = kappa * kappa + tau * tau;
        match self {
            Theory::Radius => kappa / d,
            Theory::Pitch => tau / d,
        }
    }
}

/// What to plot of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPlot {
    /// Varied key on the x axis, e.g. `rod.twist`.
    pub x: String,
    /// Result field on the y axis, a dotted path into a record, e.g.
    /// `energy.total`, `helix_radius`.
    pub y: String,
    /// Varied key that splits the points into lines (its value is the κ of
    /// the theory curves); `None`: one line.
    pub group: Option<String>,
    /// Divide x by π (twist axes).
    pub over_pi: bool,
    /// Theory curves beside the points.
    pub theory: Option<Theory>,
}

/// Points per theory curve.
const THEORY_SAMPLES: usize = 100;

/// One line of the plot: the points of one group value, sorted by x.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepLine {
    /// The group key's value (0 without a group key).
    pub group: f64,
    /// `(x, y)` of each record that has the y field.
    pub points: Vec<(f64, f64)>,
    /// The theory curve over the points' x range, if asked for.
    pub theory: Option<Vec<(f64, f64)>>,
}

fn bad(flag: &str, value: &str, allowed: &str) -> StudyError {
    StudyError::BadFlag {
        flag: flag.into(),
        value: value.into(),
        allowed: allowed.into(),
    }
}

/// The results file `path` as records; a missing or empty file is refused.
pub fn read_sweep(path: &Path) -> Result<Vec<SweepRecord>, StudyError> {
    if !path.exists() {
        return Err(StudyError::Io {
            path: path.to_path_buf(),
            reason: "no such file".into(),
        });
    }
    let records = read_results(path)?;
    if records.is_empty() {
        return Err(StudyError::Io {
            path: path.to_path_buf(),
            reason: "no result lines (a file written by ibrod sweep --out)".into(),
        });
    }
    Ok(records)
}

/// The lines of `plot` from `records`, sorted by group value. A record
/// without the y field (a failed point) is left out; a record without the
/// x or group key is an error that names the flag, since the key is not a
/// varied key of the sweep.
pub fn sweep_lines(
    records: &[SweepRecord],
    plot: &SweepPlot,
) -> Result<Vec<SweepLine>, StudyError> {
    let scale = if plot.over_pi {
        std::f64::consts::PI
    } else {
        1.0
    };
    let not_varied = |flag: &str, key: &str| bad(flag, key, "not a varied key of the sweep");
    let mut lines: Vec<SweepLine> = Vec::new();
    for rec in records {
        let x = rec
            .varied(&plot.x)
            .ok_or_else(|| not_varied("--x", &plot.x))?;
        let g = match &plot.group {
            Some(k) => rec.varied(k).ok_or_else(|| not_varied("--group", k))?,
            None => 0.0,
        };
        let Some(y) = rec.number_at(&plot.y) else {
            continue;
        };
        match lines.iter_mut().find(|l| l.group == g) {
            Some(l) => l.points.push((x / scale, y)),
            None => lines.push(SweepLine {
                group: g,
                points: vec![(x / scale, y)],
                theory: None,
            }),
        }
    }
    lines.sort_by(|a, b| a.group.total_cmp(&b.group));
    for l in &mut lines {
        l.points.sort_by(|a, b| a.0.total_cmp(&b.0));
        if let Some(th) = plot.theory {
            let lo = l.points.first().map_or(0.0, |p| p.0);
            let hi = l.points.last().map_or(1.0, |p| p.0);
            l.theory = Some(
                (0..=THEORY_SAMPLES)
                    .map(|t| {
                        let x = lo + (hi - lo) * t as f64 / THEORY_SAMPLES as f64;
                        (x, th.at(l.group, x * scale))
                    })
                    .collect(),
            );
        }
    }
    Ok(lines)
}

/// The series of `ibrod plot-sweep`: each line's points with a marker (a
/// marker and a colour a group, the legend naming the group key's value),
/// its theory curve dashed in the same colour.
pub fn sweep_series(lines: &[SweepLine], plot: &SweepPlot) -> Vec<Series> {
    let mut series = Vec::new();
    for (k, l) in lines.iter().enumerate() {
        let (marker, color) = group_style(k);
        if let Some(curve) = &l.theory {
            series.push(
                Series::from_points(format!("theory κ = {}", l.group), curve)
                    .dashed()
                    .color(color),
            );
        }
        let label = match &plot.group {
            Some(key) => format!("{} = {}", key.rsplit('.').next().unwrap_or(key), l.group),
            None => plot.y.clone(),
        };
        series.push(
            Series::from_points(label, &l.points)
                .marker(marker)
                .color(color),
        );
    }
    series
}

/// The picture of `ibrod plot-sweep` ([`sweep_series`]), axes labelled by
/// the plotted key and field.
pub fn plot_sweep(
    lines: &[SweepLine],
    plot: &SweepPlot,
    title: &str,
    log_x: bool,
    log_y: bool,
) -> Image {
    let axes = Axes {
        title: title.to_string(),
        x_label: if plot.over_pi {
            format!("{} / π", plot.x)
        } else {
            plot.x.clone()
        },
        y_label: plot.y.clone(),
        log_x,
        log_y,
        ..Axes::default()
    };
    plot_lines(&sweep_series(lines, plot), &axes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::schema::EnergyMap;
    use crate::study::sweep::PointValue;

    fn record(kappa: f64, tau: f64, radius: Option<f64>) -> SweepRecord {
        let value = |key: &str, number: f64| PointValue {
            key: key.into(),
            value: number.to_string(),
            number: Some(number),
        };
        SweepRecord {
            id: format!("{kappa}-{tau}"),
            values: vec![value("rod.curvature", kappa), value("rod.twist", tau)],
            helix_radius: radius,
            energy: Some(EnergyMap([("total".to_string(), Some(2.0 * tau))].into())),
            ..SweepRecord::default()
        }
    }

    #[test]
    fn groups_sorts_scales_and_draws_the_theory() {
        let pi = std::f64::consts::PI;
        let records = vec![
            record(1.0, 0.5 * pi, Some(0.3)),
            record(0.5, 0.25 * pi, Some(0.4)),
            record(1.0, 0.25 * pi, Some(0.5)),
            record(1.0, 0.75 * pi, None), // a failed point
        ];
        let plot = SweepPlot {
            x: "rod.twist".into(),
            y: "helix_radius".into(),
            group: Some("rod.curvature".into()),
            over_pi: true,
            theory: Some(Theory::Radius),
        };
        let lines = sweep_lines(&records, &plot).unwrap();
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0].group, 0.5);
        assert_eq!(lines[1].group, 1.0);
        let xs: Vec<f64> = lines[1].points.iter().map(|p| p.0).collect();
        assert!(
            (xs[0] - 0.25).abs() < 1e-12 && (xs[1] - 0.5).abs() < 1e-12,
            "{xs:?}"
        );
        assert_eq!(lines[1].points[0].1, 0.5);
        let th = lines[1].theory.as_ref().unwrap();
        assert_eq!(th.len(), THEORY_SAMPLES + 1);
        let (x, r) = th[THEORY_SAMPLES];
        assert!((x - 0.5).abs() < 1e-12);
        let tau = 0.5 * pi;
        assert!((r - 1.0 / (1.0 + tau * tau)).abs() < 1e-12, "{r}");
        // Pitch: τ/(κ²+τ²); a nested y path.
        assert!((Theory::Pitch.at(1.0, tau) - tau / (1.0 + tau * tau)).abs() < 1e-15);
        let energy = SweepPlot {
            y: "energy.total".into(),
            group: None,
            theory: None,
            over_pi: false,
            ..plot.clone()
        };
        let lines = sweep_lines(&records, &energy).unwrap();
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].points.len(), 4);
        assert!(lines[0].theory.is_none());
    }

    #[test]
    fn keys_that_were_not_varied_and_unknown_theories_name_their_flag() {
        let records = vec![record(1.0, 1.0, Some(0.3))];
        let plot = SweepPlot {
            x: "rod.length".into(),
            y: "helix_radius".into(),
            group: None,
            over_pi: false,
            theory: None,
        };
        let e = sweep_lines(&records, &plot).unwrap_err().to_string();
        assert_eq!(e, "--x rod.length: not a varied key of the sweep");
        let grouped = SweepPlot {
            x: "rod.twist".into(),
            group: Some("fluid.viscosity".into()),
            ..plot
        };
        let e = sweep_lines(&records, &grouped).unwrap_err().to_string();
        assert_eq!(e, "--group fluid.viscosity: not a varied key of the sweep");
        let e = Theory::parse("radii").unwrap_err().to_string();
        assert_eq!(e, "--theory radii: must be radius or pitch");
    }
}
