//! The tables: a bisection's report and a scan's table.

use super::{engine, CriticalResult, Probe, Reading, ScanPoint, RULE};
use crate::model::FluidModel;
use crate::study::sweep::clean_number;

/// The forecasts of rest of the probes cut off by their caps, as
/// `"at their last decay ratios at rest: 2.25pi by 1.3e4 s, …"`; `None`
/// when no probe has one.
fn forecasts<'a>(probes: impl IntoIterator<Item = &'a Probe>) -> Option<String> {
    let v: Vec<String> = probes
        .into_iter()
        .filter_map(|p| {
            p.projected_rest
                .map(|t| format!("{}pi by {t:.3e} s", clean_number(p.tau_over_pi)))
        })
        .collect();
    (!v.is_empty()).then(|| format!("at their last decay ratios at rest: {}", v.join(", ")))
}

impl CriticalResult {
    /// Human-readable report.
    pub fn text(&self) -> String {
        let o = &self.options;
        let mut s = format!(
            "critical twist  kappa = {} /cm, mu = {} g/(cm s), scene {}, bracket [{}pi, {}pi], tol {}pi\n",
            o.kappa, o.viscosity, o.scene, o.lo, o.hi, o.tol
        );
        let fluid = engine(o);
        if fluid != FluidModel::default() {
            s += &format!("fluid           {fluid}\n");
        }
        s += &format!("rule            {RULE} (departure = {})\n", o.departure);
        s += "probe  tau/pi    shape            contacts  buckled  departed  E_el/E_ref  E_total       t_end     at rest  dt       wall s\n";
        for (i, p) in self.probes.iter().enumerate() {
            s += &format!(
                "{:>5}  {:<8.4}  {:<15}  {:>8}  {:<7}  {:<8}  {:<10.3e}  {:<12.5e}  {:<8.2}  {:<7}  {:<7}  {:.1}\n",
                i + 1,
                p.tau_over_pi,
                p.shape,
                p.contacts,
                if p.buckled { "yes" } else { "no" },
                if p.departed { "yes" } else { "no" },
                p.elastic / p.reference_energy,
                p.energy,
                p.time,
                match p.settled {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "-",
                },
                p.time_step,
                p.wall_seconds
            );
        }
        for (name, bracket, note) in [
            ("contact", self.bracket, &self.note),
            ("departure", self.departure, &self.departure_note),
        ] {
            match (bracket, note) {
                (Some((l, h)), _) => {
                    s += &format!(
                        "tau_c/pi        {name:<9}  {:.4} (bounds {:.4} .. {:.4}, +-{:.4})\n",
                        0.5 * (l + h),
                        l,
                        h,
                        0.5 * (h - l)
                    )
                }
                (None, Some(n)) => s += &format!("tau_c/pi        {name:<9}  not bracketed: {n}\n"),
                (None, None) => {}
            }
        }
        let n = self.unsettled();
        if n > 0 {
            s += &format!(
                "not at rest     {n} of {} probes reached their cap before rest\n",
                self.probes.len()
            );
        }
        if let Some(f) = forecasts(&self.probes) {
            s += &format!("forecast        {f}\n");
        }
        s
    }
}

/// The table of a scan: for each pair, every τ with its shape, the final
/// elastic energy and its ratio to `E_ref`, both readings and whether the
/// probe came to rest; a jump (from one τ to the next the energy more than
/// doubles and lands on a probe that left the helix by the departure
/// reading, so that the tiny residues of relaxed probes do not count) is
/// marked, and each reading's first buckled τ is named.
pub fn scan_text(points: &[ScanPoint]) -> String {
    let mut s = String::from(
        "kappa  mu      tau/pi   shape            sites  E_elastic     E/E_ref     contact  departed  at rest  t_end     jump\n",
    );
    let mut pairs: Vec<(f64, f64)> = Vec::new();
    for p in points {
        if !pairs.contains(&(p.kappa, p.viscosity)) {
            pairs.push((p.kappa, p.viscosity));
        }
    }
    let mut firsts = Vec::new();
    for (k, mu) in pairs {
        let mut row: Vec<&ScanPoint> = points
            .iter()
            .filter(|p| p.kappa == k && p.viscosity == mu)
            .collect();
        row.sort_by(|a, b| a.probe.tau_over_pi.total_cmp(&b.probe.tau_over_pi));
        let mut previous: Option<f64> = None;
        for p in &row {
            let q = &p.probe;
            let jump = previous.is_some_and(|e| q.departed && q.elastic > 2.0 * e);
            previous = Some(q.elastic);
            s += &format!(
                "{:<5}  {:<6}  {:<7.4}  {:<15}  {:>5}  {:<12.5e}  {:<10.3e}  {:<7}  {:<8}  {:<7}  {:<8.1}  {}\n",
                k,
                mu,
                q.tau_over_pi,
                q.shape,
                q.contacts,
                q.elastic,
                q.elastic / q.reference_energy,
                if q.buckled { "yes" } else { "no" },
                if q.departed { "yes" } else { "no" },
                match q.settled {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "-",
                },
                q.time,
                if jump { "<- jump" } else { "" }
            );
        }
        let first = |r: Reading| {
            row.iter()
                .find(|p| r.of(&p.probe))
                .map(|p| format!("{}pi", clean_number(p.probe.tau_over_pi)))
                .unwrap_or_else(|| "none".into())
        };
        firsts.push(format!(
            "kappa = {k}, mu = {mu}: first departed at {}, first contact at {}",
            first(Reading::Departure),
            first(Reading::Contact)
        ));
        if let Some(f) = forecasts(row.iter().map(|p| &p.probe)) {
            firsts.push(format!("kappa = {k}, mu = {mu}: cut off by the cap, {f}"));
        }
    }
    for f in firsts {
        s += &f;
        s.push('\n');
    }
    s
}
