//! The runs behind the rows: one scene run with the mode's settings, a
//! critical-twist bisection, and the short texts the rows share.

use super::*;

/// Records the energies of every step.
#[derive(Default)]
pub(super) struct EnergyTrace {
    /// `(t, elastic, bend)`.
    samples: Vec<(f64, f64, f64)>,
}

impl Recorder for EnergyTrace {
    fn begin(&mut self, _: &RunFacts) -> Result<(), RecordError> {
        Ok(())
    }
    fn record(&mut self, f: &Frame) -> Result<(), RecordError> {
        if f.scalars {
            self.samples
                .push((f.time, f.energies.elastic.total(), f.energies.elastic.bend));
        }
        Ok(())
    }
    fn finish(&mut self, _: &RunEnd) -> Result<(), RecordError> {
        Ok(())
    }
}

/// A finished run with what the rows post-process.
pub(super) struct Run {
    pub(super) summary: RunSummary,
    /// Rest length L, cm.
    pub(super) length: f64,
    pub(super) positions: Vec<DVec3>,
    pub(super) start_elastic: f64,
    pub(super) trace: Vec<(f64, f64, f64)>,
    pub(super) command: String,
}

pub(super) fn run(
    st: &Settings,
    preset: &str,
    extra: &[String],
    until: f64,
    trace: bool,
) -> Result<Run, StudyError> {
    let mut scene = Scene::load(preset)?;
    let mut all = st.sets();
    all.extend(extra.iter().cloned());
    for a in &all {
        scene.set(a)?;
    }
    let scene = scene.validate()?;
    let opts = RunOptions {
        until: Some(until),
        ..Default::default()
    };
    let ((summary, positions, start_elastic, tr), dt) = with_step_halving(&scene, |sc| {
        let mut sim = simulation(sc, &opts)?;
        sim.streams = Streams::none();
        sim.track_writhe = false;
        let start_elastic = sim.model.elastic_energy().total();
        let mut tr = EnergyTrace::default();
        let summary = if trace {
            sim.run(&sc.run_facts(), &mut [&mut tr], None)?
        } else {
            sim.run(&sc.run_facts(), &mut [], None)?
        };
        Ok((
            summary,
            sim.model.rod().positions.clone(),
            start_elastic,
            tr,
        ))
    })?;
    if dt != scene.time_step {
        if let TimeStep::Fixed(dt) = dt {
            all.push(format!("time.step={dt}"));
        }
    }
    let command = crate::run::run_command(preset, &all, until);
    Ok(Run {
        summary,
        length: scene.model.geometry.length,
        positions,
        start_elastic,
        trace: tr.samples,
        command,
    })
}

pub(super) fn twist_set(tau_over_pi: f64) -> String {
    format!("rod.twist={}pi", clean_number(tau_over_pi))
}

/// How long a bisection's probes run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Probes {
    /// To the mode's end time (R3, R13).
    Fixed,
    /// To rest, or their cap (R6, R8, R10).
    Rest,
}

pub(super) fn bisect(
    st: &Settings,
    kappa: f64,
    mu: f64,
    (lo, hi, tol): (f64, f64, f64),
    extra: &[String],
    probes: Probes,
) -> Result<(CriticalResult, String), StudyError> {
    let mut sets = st.sets();
    let until = match probes {
        Probes::Rest => {
            sets.extend(st.rest_sets(mu));
            st.rest_end(mu, true)
        }
        Probes::Fixed => {
            // The fixed-time bisections (R3, R13) are at μ < 1.
            st.t_end
        }
    };
    sets.extend(extra.iter().cloned());
    let o = CriticalOptions {
        checkpoints: st.probes.clone(),
        scene: "straight".into(),
        kappa,
        viscosity: mu,
        lo,
        hi,
        tol,
        sets: sets.clone(),
        until: Some(until),
        ..Default::default()
    };
    let r = critical_twist(&o, &mut |_| {})?;
    let cmd = format!(
        "ibrod critical-twist --kappa {kappa} --viscosity {mu} --lo {lo}pi --hi {hi}pi --tol {tol}pi {} --until {}",
        sets.iter()
            .map(|a| format!("--set '{a}'"))
            .collect::<Vec<_>>()
            .join(" "),
        clean_number(until)
    );
    Ok((r, cmd))
}

pub(super) fn tc_text(r: &CriticalResult) -> String {
    match (r.bracket, &r.note) {
        (Some((l, h)), _) => format!("τc = {:.3}π [{:.3}π, {:.3}π]", 0.5 * (l + h), l, h),
        (None, Some(n)) => format!("τc not bracketed ({n})"),
        _ => "τc ?".into(),
    }
}

/// Both readings of a bisection to rest: `contact τc = …; departure τc = …`,
/// and how many probes reached their cap before rest.
pub(super) fn readings_text(r: &CriticalResult) -> String {
    let dep = match (r.departure, &r.departure_note) {
        (Some((l, h)), _) => format!("{:.3}π [{:.3}π, {:.3}π]", 0.5 * (l + h), l, h),
        (None, Some(n)) => format!("not bracketed ({n})"),
        _ => "?".into(),
    };
    let n = r.unsettled();
    let caps = if n > 0 {
        format!(
            "; {n} of {} probes not at rest by their cap ({:.0} s)",
            r.probes.len(),
            r.options.until.unwrap_or(0.0)
        )
    } else {
        format!("; all {} probes at rest", r.probes.len())
    };
    format!("contact {}; departure τc = {dep}{caps}", tc_text(r))
}

/// `, settled at 412 s` / `, not settled by 1000 s (at its last decay
/// rates at rest by about 3.1e3 s)` for a run with a settle criterion;
/// empty otherwise.
pub(super) fn settle_text(s: &RunSummary) -> String {
    match s.settled {
        Some(true) => format!(", settled at {:.0} s", s.time),
        Some(false) => {
            let forecast = match s.settle_report.map(|r| r.projected_rest) {
                Some(Some(t)) => format!(" (at its last decay rates at rest by about {t:.1e} s)"),
                Some(None) => " (not decaying: no time to rest in sight)".into(),
                None => String::new(),
            };
            format!(", not settled by {:.0} s{forecast}", s.time)
        }
        None => String::new(),
    }
}
