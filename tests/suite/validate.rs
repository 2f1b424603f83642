//! The quick validation (`ibrod validate --quick`) as a regression test that
//! bites: every quick row must run and report, and each row's key figures
//! (τc, radius, pitch, contact count, peak-bend time, …) must stay at the
//! values pinned below, within a tolerance whose reason is stated. A change
//! that moves a number on purpose (a new default, a scheme) re-pins it, and
//! says so. Run with `cargo test --release --test suite validate:: -- --nocapture`
//! (a few minutes).

use ibrod::study::validate::{rows_of, validate, Mode, RowResult};

/// How far a pinned figure may move.
#[derive(Clone, Copy, Debug)]
enum Tol {
    /// `|got - want| <= x`.
    Abs(f64),
    /// `|got - want| <= x |want|`.
    Rel(f64),
}
use Tol::{Abs, Rel};

impl Tol {
    fn holds(self, got: f64, want: f64) -> bool {
        let d = (got - want).abs();
        match self {
            Abs(x) => d <= x,
            Rel(x) => d <= x * want.abs(),
        }
    }
}

// The reasons for the tolerances. Each run is deterministic and
// bit-identical on one machine with any thread count; the tolerances leave
// room for another processor (rustfft picks its AVX or SSE kernels at run
// time, whose round-off differs) and nothing more.
/// A count (contact sites, steps in which the energy rose): exact.
const COUNT: &str = "a count";
/// A bisection midpoint: it moves only by whole bracket steps (0.25π at 32³),
/// i.e. when a probe's outcome changes.
const BISECTION: &str = "a bisection midpoint";
/// The time of a maximum sampled every step: one step (0.02 s).
const SAMPLED: &str = "sampled every step";
/// Decades of a small quantity (relaxation ratio, Re): 0.01 decade.
const LOG: &str = "decades";
/// A state the rod settles into (helix, ring): round-off decays, 1e-4.
const STATE: &str = "a settled state";
/// A state reached through a buckling instability seeded by 1e-4 noise: the
/// seed outweighs round-off by twelve orders, 1e-3 leaves room for growth.
const BUCKLE: &str = "after a buckle";
/// Differences of short smooth runs (the convergence ratios): 1e-6.
const SMOOTH_SHORT: &str = "a short smooth run";
/// The time a run settled at, or reached unsettled (its cap less at most a
/// step): 0.1 s.
const SETTLE: &str = "the time a run settled";
/// Small residuals (out-of-plane excursion, drift): 1 %.
const SMALL: &str = "a small residual";

struct Pin {
    row: &'static str,
    figure: &'static str,
    value: f64,
    tol: Tol,
    why: &'static str,
}

const fn pin(
    row: &'static str,
    figure: &'static str,
    value: f64,
    tol: Tol,
    why: &'static str,
) -> Pin {
    Pin {
        row,
        figure,
        value,
        tol,
        why,
    }
}

/// Pinned at the quick settings: 32³, c = h = 0.3125
/// cm, 60 points, midpoint at dt = 0.02 s, tilt and noise 1e-4; μ ≥ 1 euler
/// at the auto step until settled (cap 40 μ·s). Values from `ibrod validate
/// --quick --json` (`assets/studies/validate-quick.json`).
#[rustfmt::skip]
const PINS: &[Pin] = &[
    pin("R1", "log10_elastic_ratio", -4.007926604860321, Abs(0.01), LOG),
    pin("R1", "log10_max_curvature", -5.814240838775299, Abs(0.01), LOG),
    pin("R2", "k1.5/radius", 1.083900216268912, Rel(1e-4), STATE),
    pin("R2", "k1/radius", 1.0128211894851995, Rel(1e-4), STATE),
    pin("R3", "tau_c/pi", 3.78125, Abs(1e-9), BISECTION),
    pin("R4", "contact_sites", 1.0, Abs(0.0), COUNT),
    pin("R4", "elastic_energy", 6.9354167295667315, Rel(1e-3), BUCKLE),
    pin("R4", "elastic_rises", 0.0, Abs(0.0), COUNT),
    pin("R4", "peak_bend", 4.20820435702977, Rel(1e-3), BUCKLE),
    pin("R4", "peak_bend_time", 19.079999999999682, Abs(0.021), SAMPLED),
    pin("R5", "4.25pi/contact_sites", 1.0, Abs(0.0), COUNT),
    pin("R5", "4.25pi/writhe", -2.786352194810413, Rel(1e-3), BUCKLE),
    pin("R5", "4.5pi/contact_sites", 1.0, Abs(0.0), COUNT),
    pin("R5", "4.5pi/writhe", -3.3319628394746745, Rel(1e-3), BUCKLE),
    pin("R5", "4.75pi/contact_sites", 1.0, Abs(0.0), COUNT),
    pin("R5", "4.75pi/writhe", -2.9179360424091545, Rel(1e-3), BUCKLE),
    pin("R6", "tau_c/pi", 2.359375, Abs(1e-9), BISECTION),
    pin("R7", "k1_t0.5pi/pitch", 0.44628512987964775, Rel(1e-4), STATE),
    pin("R7", "k1_t0.5pi/radius", 0.36785250216095405, Rel(1e-4), STATE),
    pin("R7", "k1_t1pi/pitch", 0.3015869721551907, Rel(1e-4), STATE),
    pin("R7", "k1_t1pi/radius", 0.093321035646269, Rel(1e-4), STATE),
    pin("R9", "mu0.1/contact_sites", 1.0, Abs(0.0), COUNT),
    pin("R9", "mu0.1/log10_reynolds", 1.5322969024170638, Abs(0.01), LOG),
    pin("R9", "mu1/contact_sites", 1.0, Abs(0.0), COUNT),
    pin("R9", "mu1/log10_reynolds", -0.11134021983165317, Abs(0.01), LOG),
    pin("R9", "mu1/time", 39.980070255631716, Abs(0.1), SETTLE),
    pin("R11", "mu0.01/pitch", 0.44628512987964775, Rel(1e-4), STATE),
    pin("R11", "mu0.01/radius", 0.36785250216095405, Rel(1e-4), STATE),
    pin("R11", "mu0.1/pitch", 0.5433104465102742, Rel(1e-4), STATE),
    pin("R11", "mu0.1/radius", 0.4784817772480167, Rel(1e-4), STATE),
    pin("R11", "mu1/pitch", 2.1608457174508247, Rel(1e-3), BUCKLE),
    pin("R11", "mu1/radius", 0.6857696917176467, Rel(1e-3), BUCKLE),
    pin("R12", "0/ratio_total", 2.6793192904598366, Rel(1e-6), SMOOTH_SHORT),
    pin("R12", "0/ratio_u", 2.638144536143576, Rel(1e-6), SMOOTH_SHORT),
    pin("R12", "0/ratio_v", 2.71665902002948, Rel(1e-6), SMOOTH_SHORT),
    pin("R12", "0/ratio_w", 2.669914551023895, Rel(1e-6), SMOOTH_SHORT),
    pin("C1", "max_out_of_plane", 0.00019394143674446562, Rel(1e-2), SMALL),
    pin("C1", "max_radius_error/r1", 0.00031462309094660467, Rel(1e-2), SMALL),
    pin("C1", "mean_radius", 2.5003131514253223, Rel(1e-4), STATE),
    pin("C2", "threshold", 2.703125, Abs(1e-9), BISECTION),
    pin("C2", "threshold_interpolated", 2.7157522085367853, Rel(1e-3), STATE),
    pin("C3", "linking_drift", 0.016064561483892348, Rel(1e-2), SMALL),
    pin("C3", "max_out_of_plane", 1.1878472839579535, Rel(1e-2), SMALL),
    pin("C3", "writhe_max", 3.1555908772473478, Rel(1e-3), BUCKLE),
];

/// The pins that do not hold in `rows`, one line each (a missing row or
/// figure counts as moved).
fn moved(rows: &[RowResult]) -> Vec<String> {
    let mut out = Vec::new();
    for p in PINS {
        let got = rows
            .iter()
            .find(|r| r.row == p.row)
            .and_then(|r| r.figures.iter().find(|f| f.name == p.figure))
            .map(|f| f.value);
        match got {
            Some(g) if p.tol.holds(g, p.value) => {}
            Some(g) => out.push(format!(
                "{} {}: {g} (pinned {} within {:?}: {})",
                p.row, p.figure, p.value, p.tol, p.why
            )),
            None => out.push(format!("{} {}: not reported", p.row, p.figure)),
        }
    }
    out
}

#[test]
fn pins_catch_a_moved_figure() {
    use ibrod::study::validate::{Figure, Verdict};
    let row = |name: &str, figures: Vec<(&str, f64)>| RowResult {
        row: name.into(),
        paper: String::new(),
        ibrod: String::new(),
        verdict: Verdict::Partial,
        criterion: String::new(),
        seconds: 0.0,
        commands: Vec::new(),
        figures: figures
            .into_iter()
            .map(|(n, v)| Figure {
                name: n.into(),
                value: v,
            })
            .collect(),
    };
    // Every pin at its value: nothing moved.
    let mut rows: Vec<RowResult> = Vec::new();
    for p in PINS {
        match rows.iter_mut().find(|r| r.row == p.row) {
            Some(r) => r.figures.push(Figure {
                name: p.figure.into(),
                value: p.value,
            }),
            None => rows.push(row(p.row, vec![(p.figure, p.value)])),
        }
    }
    assert!(moved(&rows).is_empty());
    // One radius off by 1e-3 of itself, one count off by one, one figure gone.
    let r2 = rows.iter_mut().find(|r| r.row == "R2").unwrap();
    r2.figures[0].value *= 1.001;
    let r4 = rows.iter_mut().find(|r| r.row == "R4").unwrap();
    r4.figures
        .iter_mut()
        .find(|f| f.name == "contact_sites")
        .unwrap()
        .value += 1.0;
    rows.iter_mut()
        .find(|r| r.row == "R3")
        .unwrap()
        .figures
        .clear();
    let m = moved(&rows);
    assert_eq!(m.len(), 3, "{m:?}");
}

#[test]
fn quick_validation_keeps_its_figures() {
    let report = validate(Mode::Quick, &[], &[], &mut |r| {
        eprintln!("{} {} in {:.0} s", r.row, r.verdict.name(), r.seconds)
    })
    .expect("quick validation runs");
    println!("{}", report.text());
    let rows: Vec<&str> = report.rows.iter().map(|r| r.row.as_str()).collect();
    assert_eq!(rows, rows_of(Mode::Quick), "every quick row reports");
    for r in &report.rows {
        assert!(!r.ibrod.is_empty(), "{} reports a value", r.row);
        assert!(!r.commands.is_empty(), "{} names its command", r.row);
        assert!(!r.figures.is_empty(), "{} reports figures", r.row);
    }
    let m = moved(&report.rows);
    assert!(m.is_empty(), "quick figures moved:\n{}", m.join("\n"));
}
