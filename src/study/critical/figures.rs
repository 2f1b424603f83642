//! The figures: the energy against the twist of a scan (paper Fig. 5)
//! and τc against μ of a map (paper Fig. 8).

use super::{engine, CriticalResult, ScanPoint};
use crate::model::FluidModel;
use crate::render::{group_style, plot_lines, Axes, Image, Marker, Series};

/// The paper's Fig. 5 from a scan: the final elastic energy against τ/π, a
/// line a curvature κ (the first viscosity met for each), with the probes
/// that touch themselves marked by a second, larger marker.
pub fn plot_scan(points: &[ScanPoint], log_y: bool) -> Image {
    let mut kappas: Vec<f64> = Vec::new();
    for p in points {
        if !kappas.contains(&p.kappa) {
            kappas.push(p.kappa);
        }
    }
    let mut series = Vec::new();
    for (k, &kappa) in kappas.iter().enumerate() {
        let mut pts: Vec<(f64, f64, bool)> = points
            .iter()
            .filter(|p| p.kappa == kappa)
            .map(|p| (p.probe.tau_over_pi, p.probe.elastic, p.probe.buckled))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (marker, color) = group_style(k);
        let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
        series.push(
            Series::from_points(format!("κ = {kappa}"), &line)
                .marker(marker)
                .color(color),
        );
        let touching: Vec<(f64, f64)> = pts.iter().filter(|p| p.2).map(|p| (p.0, p.1)).collect();
        if !touching.is_empty() {
            series.push(
                Series::from_points(String::new(), &touching)
                    .scatter(crate::render::Marker::Cross)
                    .color(color),
            );
        }
    }
    let axes = Axes {
        title: "elastic energy at rest vs twist (x: self-contact)".into(),
        x_label: "τ / π".into(),
        y_label: "E_elastic (g cm²/s²)".into(),
        log_y,
        ..Axes::default()
    };
    plot_lines(&series, &axes)
}

/// The paper's Fig. 8 from critical-twist results: τc/π against μ (log),
/// a line of points a curvature κ (in the order first met) for each fluid
/// engine, the contact reading. The grid's lines are solid and the
/// creeping-flow engine's dashed, in the same colour for the same κ; where
/// the departure reading of a pair differs from its contact reading it is
/// drawn beside it as a cross of that colour.
pub fn plot_critical(results: &[CriticalResult]) -> Image {
    let axes = Axes {
        title: "critical twist vs viscosity".into(),
        x_label: "viscosity μ (g/(cm s))".into(),
        y_label: "τc / π".into(),
        log_x: true,
        ..Axes::default()
    };
    plot_lines(&critical_series(results), &axes)
}

/// The series of [`plot_critical`].
pub fn critical_series(results: &[CriticalResult]) -> Vec<Series> {
    let mut kappas: Vec<f64> = Vec::new();
    let mut engines: Vec<FluidModel> = Vec::new();
    let tagged: Vec<(&CriticalResult, FluidModel)> =
        results.iter().map(|r| (r, engine(&r.options))).collect();
    for (r, e) in &tagged {
        if !kappas.contains(&r.options.kappa) {
            kappas.push(r.options.kappa);
        }
        if !engines.contains(e) {
            engines.push(*e);
        }
    }
    let mut series = Vec::new();
    for (k, &kappa) in kappas.iter().enumerate() {
        let (marker, color) = group_style(k);
        for &e in &engines {
            let mine: Vec<&CriticalResult> = tagged
                .iter()
                .filter(|(r, en)| r.options.kappa == kappa && *en == e)
                .map(|(r, _)| *r)
                .collect();
            if mine.is_empty() {
                continue;
            }
            let label = if engines.len() > 1 && e == FluidModel::Stokes {
                format!("κ = {kappa}, Stokes")
            } else {
                format!("κ = {kappa}")
            };
            let pts: Vec<(f64, f64)> = mine
                .iter()
                .filter_map(|r| r.tau_c().map(|t| (r.options.viscosity, t)))
                .collect();
            let mut line = Series::from_points(label, &pts).marker(marker).color(color);
            if e == FluidModel::Stokes {
                line = line.dashed();
            }
            series.push(line);
            let apart: Vec<(f64, f64)> = mine
                .iter()
                .filter_map(|r| match (r.tau_c_departure(), r.tau_c()) {
                    (Some(d), Some(c)) if (d - c).abs() > 1e-9 => Some((r.options.viscosity, d)),
                    (Some(d), None) => Some((r.options.viscosity, d)),
                    _ => None,
                })
                .collect();
            if !apart.is_empty() {
                series.push(
                    Series::from_points(format!("κ = {kappa}, departure"), &apart)
                        .scatter(Marker::Cross)
                        .color(color),
                );
            }
        }
    }
    series
}
