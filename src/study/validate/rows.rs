//! The rows R1–R13 and C1–C3: each runs what it needs (`runs`), applies
//! its criterion and returns its texts and key figures.

use super::*;

fn ring_mode(st: &Settings) -> RingSettings {
    RingSettings::of(st.mode)
}

fn c1(st: &Settings) -> Result<RowOut, StudyError> {
    let rs = ring_mode(st);
    let r = crate::study::ring::run_ring(
        "twisted-ring",
        &rs.sets(&st.extra),
        RING_P_STABLE,
        rs.t_stable,
        false,
    )?;
    let rel = r.max_radius_error / r.equilibrium_radius;
    let ok = rel < C1_RADIUS_TOLERANCE && !r.buckled();
    // The discrete ring at rest has chords ds = 2π r0/M, so its points sit
    // on the circle of radius r1 (π/M)/sin(π/M).
    let m = rs.points as f64;
    let discrete =
        r.equilibrium_radius * (std::f64::consts::PI / m) / (std::f64::consts::PI / m).sin();
    Ok(RowOut::new(
        format!(
            "p = {RING_P_STABLE} < 2.598: stays a circle of radius r1 = r0 cos β = {:.10} cm",
            r.equilibrium_radius
        ),
        format!(
            "mean radius {:.7} cm at {} s ({:+.1e} cm from r1, {:+.1e} cm from the discrete ring's r1 (π/M)/sin(π/M) = {discrete:.7}), max |r̄ - r1| over the run {:.2e} cm ({:.1e} r1), radial spread {:.1e} cm, out of plane {:.1e} cm",
            r.last.mean_radius,
            rs.t_stable,
            r.last.mean_radius - r.equilibrium_radius,
            r.last.mean_radius - discrete,
            r.max_radius_error,
            rel,
            r.last.radial_spread,
            r.max_out_of_plane
        ),
        Verdict::of(ok),
        format!("max |r̄(t) - r1| < {C1_RADIUS_TOLERANCE:e} r1 and no buckling (out of plane < 0.1 r0)"),
        vec![r.command],
    )
    .with([
        ("mean_radius".into(), r.last.mean_radius),
        ("max_radius_error/r1".into(), rel),
        ("max_out_of_plane".into(), r.max_out_of_plane),
    ]))
}

fn c2(st: &Settings) -> Result<RowOut, StudyError> {
    use crate::study::ring::{critical_ring_twist, michell_threshold};
    let rs = ring_mode(st);
    let (lo, hi, tol) = rs.bisection;
    let mut sets = rs.sets(&st.extra);
    sets.insert(0, format!("rod.ring_seed={C2_SEED}"));
    let r = critical_ring_twist("twisted-ring", &sets, RING_P_COIL, lo, hi, tol, rs.t_probe)?;
    let tc = michell_threshold(0.3, 0.2);
    let probes: Vec<String> = r
        .probes
        .iter()
        .map(|(p, b, g, z)| format!("{p}{}(σ {g:+.3}/s, z {z:.1e})", if *b { "↑" } else { "○" }))
        .collect();
    let mut figures = Vec::new();
    let (text, verdict) = match r.bracket {
        Some((a, b)) => {
            let mid = 0.5 * (a + b);
            let rate = |x: f64| {
                r.probes
                    .iter()
                    .find(|q| q.0 == x)
                    .map(|q| q.2)
                    .unwrap_or(f64::NAN)
            };
            let (ga, gb) = (rate(a), rate(b));
            let zero = a + (b - a) * ga / (ga - gb);
            let within = a <= tc + tol && b >= tc - tol;
            figures.push(("threshold".to_string(), mid));
            figures.push(("threshold_interpolated".to_string(), zero));
            (
                format!(
                    "excess twist at threshold {mid:.3} [{a:.3}, {b:.3}] turns ({:+.1} % from Michell; σ = 0 at {zero:.3} by linear interpolation between the bracket's ends); probes x(unstable ↑ / stable ○, growth rate, max out-of-plane cm): {}",
                    100.0 * (mid - tc) / tc,
                    probes.join(" ")
                ),
                if within {
                    Verdict::Reproduced
                } else if b > tc {
                    Verdict::Partial
                } else {
                    Verdict::NotReproduced
                },
            )
        }
        None => (
            format!("not bracketed in [{lo}, {hi}]: {}", probes.join(" ")),
            Verdict::NotReproduced,
        ),
    };
    Ok(RowOut::new(
        format!("Michell: Tw_c = √3 a/a3 = {tc:.3} turns (inextensible, unshearable, no fluid)"),
        text,
        verdict,
        format!(
            "bisection over the excess twist x = p - τ r0 (p = {RING_P_COIL} turns, τ = (p - x)/r0); bracket within {tol} turns of 2.598 (partial: above it); unstable = the out-of-plane excursion z grows over [T/2, T] (least-squares slope of ln z > 0, T = {} s) or exceeds 0.1 r0; probes seeded with rod.ring_seed = {C2_SEED} cm",
            rs.t_probe
        ),
        r.commands,
    )
    .with(figures))
}

fn c3(st: &Settings) -> Result<RowOut, StudyError> {
    let rs = ring_mode(st);
    let r = crate::study::ring::run_ring(
        "twisted-ring-coil",
        &rs.sets(&st.extra),
        RING_P_COIL,
        rs.t_buckle,
        true,
    )?;
    let Some(lk) = r.linking else {
        return Ok(RowOut::new(
            String::new(),
            "no linking number recorded".into(),
            Verdict::NotReproduced,
            String::new(),
            vec![r.command],
        ));
    };
    let ok = lk.max_drift < C3_LINKING_TOLERANCE && r.buckled();
    Ok(RowOut::new(
        format!("p = {RING_P_COIL}: the ring buckles and coils; Lk = Tw + Wr is conserved"),
        format!(
            "Lk(0) = {:.4}, max |Lk - Lk(0)| = {:.2e} over {} s; Wr in [{:.3}, {:.3}], Tw in [{:.3}, {:.3}]; max out of plane {:.2} cm",
            lk.initial,
            lk.max_drift,
            rs.t_buckle,
            lk.writhe_range.0,
            lk.writhe_range.1,
            lk.twist_range.0,
            lk.twist_range.1,
            r.max_out_of_plane
        ),
        Verdict::of(ok),
        format!("max |Lk(t) - Lk(0)| < {C3_LINKING_TOLERANCE} turns while the ring buckles (out of plane > 0.1 r0)"),
        vec![r.command],
    )
    .with([
        ("linking_drift".into(), lk.max_drift),
        ("writhe_max".into(), lk.writhe_range.1),
        ("max_out_of_plane".into(), r.max_out_of_plane),
    ]))
}

/// What a row function finds, before the wall time is added.
struct RowOut {
    paper: String,
    ibrod: String,
    verdict: Verdict,
    criterion: String,
    commands: Vec<String>,
    figures: Vec<Figure>,
}

impl RowOut {
    fn new(
        paper: String,
        ibrod: String,
        verdict: Verdict,
        criterion: String,
        commands: Vec<String>,
    ) -> RowOut {
        RowOut {
            paper,
            ibrod,
            verdict,
            criterion,
            commands,
            figures: Vec::new(),
        }
    }

    /// Adds key figures (`name`, value); a non-finite value is left out, so
    /// a figure that was not measured is absent rather than NaN.
    fn with(mut self, figures: impl IntoIterator<Item = (String, f64)>) -> RowOut {
        self.figures.extend(
            figures
                .into_iter()
                .filter(|(_, v)| v.is_finite())
                .map(|(name, value)| Figure { name, value }),
        );
        self
    }
}

fn r1(st: &Settings) -> Result<RowOut, StudyError> {
    // The relaxation is exponential and slow (the shear mode decays by
    // rotational drag alone), so this row runs as long as the viscous rows.
    // The tilt ε alone: the noise's wavelengths shorter than the kernel are
    // invisible to the fluid (spreading and interpolation average them out),
    // so their elastic energy hardly relaxes (64³, noise 1e-4: E/E(0) = 0.66
    // after 60 s) and "E → 0" would test the seed, not the relaxation.
    let r = run(
        st,
        "straight",
        &[twist_set(0.0), "rod.noise=0".to_string()],
        st.t_end_viscous,
        false,
    )?;
    let e = r.summary.energies.elastic.total();
    let k = r.summary.diagnostics.max_curvature;
    let ok = k < 1e-3 && e < 1e-6 * r.start_elastic;
    Ok(RowOut::new(
        "relaxes to straight, E → 0".into(),
        format!(
            "{} at {} s, max curvature {k:.2e} /cm, E {e:.2e} (start {:.2e}, ratio {:.1e})",
            r.summary.shape,
            st.t_end_viscous,
            r.start_elastic,
            e / r.start_elastic
        ),
        Verdict::of(ok),
        "max curvature < 1e-3 /cm and E_elastic < 1e-6 E_elastic(0)".into(),
        vec![r.command],
    )
    .with([
        ("log10_max_curvature".into(), k.log10()),
        ("log10_elastic_ratio".into(), (e / r.start_elastic).log10()),
    ]))
}

fn r2(st: &Settings) -> Result<RowOut, StudyError> {
    let tol = if st.mode == Mode::Quick { 0.10 } else { 0.05 };
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut ok = true;
    let mut figures = Vec::new();
    for kappa in [1.0, 1.5] {
        let r = run(
            st,
            "ring",
            &[format!("rod.curvature=[{kappa}, 0.0]"), twist_set(0.0)],
            st.t_end,
            false,
        )?;
        let fit = fit_helix(&r.positions);
        let rad = fit.map(|f| f.radius).unwrap_or(f64::NAN);
        let err = (rad * kappa - 1.0).abs();
        ok &= err <= tol;
        figures.push((format!("k{kappa}/radius"), rad));
        parts.push(format!(
            "κ={kappa}: {}, r = {rad:.4} (1/κ = {:.4}, {:+.1} %)",
            r.summary.shape,
            1.0 / kappa,
            100.0 * (rad * kappa - 1.0)
        ));
        cmds.push(r.command);
    }
    Ok(RowOut::new(
        "ring of radius 1/κ (κ = 1, 1.5)".into(),
        parts.join("; "),
        Verdict::of(ok),
        format!("fitted radius within {:.0} % of 1/κ for both", tol * 100.0),
        cmds,
    )
    .with(figures))
}

fn straight_below(
    st: &Settings,
    r: &CriticalResult,
) -> Result<Option<(bool, String, String)>, StudyError> {
    // The highest relaxed probe, run on to the long end time (a transient
    // buckle that unwinds leaves the rod slightly curved at the probe's end):
    // straight, with twist ≈ τL/2π turns.
    if r.bracket.is_none() {
        return Ok(None);
    }
    let Some(p) = r
        .probes
        .iter()
        .filter(|p| !p.buckled)
        .max_by(|a, b| a.tau_over_pi.total_cmp(&b.tau_over_pi))
    else {
        return Ok(None);
    };
    let tau = p.tau_over_pi;
    let run = run(st, "straight", &[twist_set(tau)], st.t_end_viscous, false)?;
    let s = &run.summary;
    // q = τL/2π with τ = tau·π.
    let turns = tau * run.length / 2.0;
    let tw = s.diagnostics.twist;
    let ok = s.shape.name() == "straight" && (tw - turns).abs() <= 0.25;
    Ok(Some((
        ok,
        format!(
            "at τ = {tau:.3}π the rod ends {} at {} s with Tw = {tw:.2} turns (τL/2π = {turns:.2})",
            s.shape.name(),
            st.t_end_viscous
        ),
        run.command,
    )))
}

fn r3(st: &Settings) -> Result<RowOut, StudyError> {
    let (r, cmd) = bisect(st, 0.0, 0.01, (2.0, 5.0, st.tol), &[], Probes::Fixed)?;
    let below = straight_below(st, &r)?;
    let mut cmds = vec![cmd];
    cmds.extend(below.as_ref().map(|b| b.2.clone()));
    let verdict = match (r.tau_c(), &below) {
        (Some(t), Some((true, _, _))) if (3.5..=4.1).contains(&t) => Verdict::Reproduced,
        (Some(_), _) => Verdict::Partial,
        _ => Verdict::NotReproduced,
    };
    Ok(RowOut::new(
        "3.79π < τc < 3.80π (κ = 0, μ = 0.01)".into(),
        format!(
            "{}; {}",
            tc_text(&r),
            below.as_ref().map(|b| b.1.clone()).unwrap_or_default()
        ),
        verdict,
        format!(
            "τc in [3.5π, 4.1π], and the highest relaxed probe run on to {} s ends straight with Tw within 0.25 turns of τL/2π (partial: bracketed elsewhere, or not straight)",
            st.t_end_viscous
        ),
        cmds,
    )
    .with([("tau_c/pi".into(), r.tau_c().unwrap_or(f64::NAN))]))
}

fn r4(st: &Settings) -> Result<RowOut, StudyError> {
    let r = run(st, "loop", &[twist_set(4.0)], st.t_end, true)?;
    let s = &r.summary;
    let m = r.positions.len();
    let mid = s.contacts.iter().any(|c| {
        let centre = 0.5 * (c.first + c.second) as f64 / (m - 1) as f64;
        (centre - 0.5).abs() < 1.0 / 6.0
    });
    let rises = r
        .trace
        .windows(2)
        .filter(|w| w[1].1 > w[0].1 * (1.0 + 1e-9) + 1e-12)
        .count();
    let largest_rise = r
        .trace
        .windows(2)
        .map(|w| w[1].1 - w[0].1)
        .fold(0.0, f64::max);
    let e = &s.energies.elastic;
    let negligible = (e.shear + e.stretch) < 0.05 * e.total().max(1e-12);
    let shape_ok = s.contacts.len() == 1 && mid;
    let monotone = rises == 0;
    let verdict = match (shape_ok, monotone && negligible) {
        (true, true) => Verdict::Reproduced,
        (false, false) => Verdict::NotReproduced,
        _ => Verdict::Partial,
    };
    Ok(RowOut::new(
        "loop in the middle; bend rises t≈1–2 s; E_elastic monotone".into(),
        format!(
            "{}; peak bend {:.3} at t = {:.2} s; elastic rose in {rises} of {} steps (largest rise {:.2e}, {:.2} % of E(0) = {:.2}); shear+stretch {:.1e} of {:.3e}",
            describe_shape(s.shape, &s.contacts),
            s.peak_bend.0,
            s.peak_bend.1,
            r.trace.len().saturating_sub(1),
            largest_rise,
            100.0 * largest_rise / r.start_elastic.max(1e-300),
            r.start_elastic,
            e.shear + e.stretch,
            e.total()
        ),
        verdict,
        "one contact site within L/6 of the middle, elastic energy never rising, shear+stretch < 5 % (partial: one of the two)".into(),
        vec![r.command],
    )
    .with([
        ("contact_sites".into(), s.contacts.len() as f64),
        ("peak_bend".into(), s.peak_bend.0),
        ("peak_bend_time".into(), s.peak_bend.1),
        ("elastic_rises".into(), rises as f64),
        ("elastic_energy".into(), e.total()),
    ]))
}

fn r5(st: &Settings) -> Result<RowOut, StudyError> {
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut n_ok = 0;
    let taus = [4.25, 4.5, 4.75];
    let mut figures = Vec::new();
    for t in taus {
        let r = run(st, "loop", &[twist_set(t)], st.t_end, false)?;
        figures.push((
            format!("{t}pi/contact_sites"),
            r.summary.contacts.len() as f64,
        ));
        figures.push((
            format!("{t}pi/writhe"),
            r.summary.diagnostics.writhe.unwrap_or(f64::NAN),
        ));
        if r.summary.contacts.len() >= 2 {
            n_ok += 1;
        }
        parts.push(format!(
            "{t}π: {}",
            describe_shape(r.summary.shape, &r.summary.contacts)
        ));
        cmds.push(r.command);
    }
    let verdict = match n_ok {
        3 => Verdict::Reproduced,
        0 => Verdict::NotReproduced,
        _ => Verdict::Partial,
    };
    Ok(RowOut::new(
        "τ = 4.25π…4.75π: several contact sites".into(),
        parts.join("; "),
        verdict,
        ">= 2 contact sites at each of 4.25π, 4.5π, 4.75π (partial: some)".into(),
        cmds,
    )
    .with(figures))
}

fn r6(st: &Settings) -> Result<RowOut, StudyError> {
    // Fig. 4's "stable helices below τc, post-buckled helices above": the
    // helix the rod leaves, so the verdict reads the departure τc; the
    // contact τc is reported beside it.
    let (r, cmd) = bisect(st, 1.5, 0.01, (1.5, 4.0, st.tol), &[], Probes::Rest)?;
    let verdict = match r.tau_c_departure() {
        Some(t) if (2.5..=3.0).contains(&t) => Verdict::Reproduced,
        Some(_) => Verdict::Partial,
        None => Verdict::NotReproduced,
    };
    Ok(RowOut::new(
        "κ = 1.5: τc ≈ 2.75π (stable helices below, post-buckled above)".into(),
        readings_text(&r),
        verdict,
        "departure τc in [2.5π, 3.0π] (partial: bracketed elsewhere); probes to rest; the contact τc beside it".into(),
        vec![cmd],
    )
    .with([
        ("tau_c/pi".into(), r.tau_c().unwrap_or(f64::NAN)),
        (
            "departure/tau_c/pi".into(),
            r.tau_c_departure().unwrap_or(f64::NAN),
        ),
        ("unsettled_probes".into(), r.unsettled() as f64),
    ]))
}

fn helix_point(
    st: &Settings,
    (kappa, tau, mu): (f64, f64, f64),
    extra: &[String],
    to_rest: bool,
) -> Result<(Option<HelixFit>, String, String), StudyError> {
    let mut sets = vec![
        format!("rod.curvature=[{kappa}, 0.0]"),
        twist_set(tau),
        format!("fluid.viscosity={mu}"),
    ];
    let until = if to_rest {
        sets.extend(st.rest_sets(mu));
        st.rest_end(mu, false)
    } else {
        // The fixed-time runs are all at μ < 1.
        st.t_end
    };
    sets.extend(extra.iter().cloned());
    let r = run(st, "helix", &sets, until, false)?;
    let fit = fit_helix(&r.positions);
    Ok((
        fit,
        format!("{}{}", r.summary.shape.name(), settle_text(&r.summary)),
        r.command,
    ))
}

fn r7(st: &Settings) -> Result<RowOut, StudyError> {
    let cases: Vec<(f64, f64)> = match st.mode {
        Mode::Quick => vec![(1.0, 0.5), (1.0, 1.0)],
        Mode::Full => vec![
            (0.5, 0.5),
            (0.5, 1.0),
            (1.0, 0.5),
            (1.0, 1.0),
            (1.5, 0.5),
            (1.5, 1.0),
        ],
    };
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut ok = true;
    let mut gap_b54 = 0.0;
    let mut figures = Vec::new();
    for (k, t) in &cases {
        let tau = t * std::f64::consts::PI;
        let (r_th, p_th) = (k / (k * k + tau * tau), tau / (k * k + tau * tau));
        let (fit, shape, cmd) = helix_point(st, (*k, *t, 0.01), &[], false)?;
        let (r, p) = fit
            .map(|f| (f.radius, f.rise_per_radian))
            .unwrap_or((f64::NAN, f64::NAN));
        let (er, ep) = (r / r_th - 1.0, p / p_th - 1.0);
        ok &= er.abs() <= 0.1 && ep.abs() <= 0.1;
        if (*k, *t) == (1.0, 1.0) {
            gap_b54 = er.abs().max(ep.abs());
        }
        figures.push((format!("k{k}_t{t}pi/radius"), r));
        figures.push((format!("k{k}_t{t}pi/pitch"), p));
        parts.push(format!(
            "κ={k},τ={t}π: {shape} r {r:.4} ({:+.1} %) p {p:.4} ({:+.1} %)",
            100.0 * er,
            100.0 * ep
        ));
        cmds.push(cmd);
    }
    let mut verdict = Verdict::of(ok);
    if st.mode == Mode::Full {
        // b × 10 at κ = 1, τ = π: the gap to theory should shrink.
        let stiff = vec![
            "rod.shear_modulus=[540.0, 540.0]".to_string(),
            "rod.stretch_modulus=540.0".to_string(),
            "time.step=0.0025".to_string(),
        ];
        let (fit, shape, cmd) = helix_point(st, (1.0, 1.0, 0.01), &stiff, false)?;
        let tau = std::f64::consts::PI;
        let (r_th, p_th) = (1.0 / (1.0 + tau * tau), tau / (1.0 + tau * tau));
        let (r, p) = fit
            .map(|f| (f.radius, f.rise_per_radian))
            .unwrap_or((f64::NAN, f64::NAN));
        let gap = (r / r_th - 1.0).abs().max((p / p_th - 1.0).abs());
        parts.push(format!(
            "b=540 (dt 0.0025): {shape} r {r:.4} p {p:.4}, gap {:.1} % vs {:.1} % at b=54",
            100.0 * gap,
            100.0 * gap_b54
        ));
        cmds.push(cmd);
        if ok && (gap.is_nan() || gap_b54.is_nan() || gap >= gap_b54) {
            verdict = Verdict::Partial;
        }
    }
    Ok(RowOut::new(
        "r = κ/(κ²+τ²), p = τ/(κ²+τ²), slightly above theory".into(),
        parts.join("; "),
        verdict,
        match st.mode {
            Mode::Quick => "radius and pitch within 10 % of eq. 23 (the b × 10 check is full only)".into(),
            Mode::Full => "within 10 % at b = 54 for κ = 0.5, 1, 1.5 and τ = 0.5π, π; gap shrinks at b = 540 (partial: not)".into(),
        },
        cmds,
    )
    .with(figures))
}

fn r8(st: &Settings) -> Result<RowOut, StudyError> {
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    // Fig. 5 is the energy at rest against τ, so the row reads the
    // departure τc (the energy leaving the helix's zero); the contact τc is
    // reported beside it. Per κ: τc, or the upper bound lo when the first
    // probe already departed (then the jump is not seen: at best partial).
    let mut tcs = Vec::new();
    let mut jumps = true;
    let mut bounded_only = false;
    let mut figures = Vec::new();
    let mut unsettled = 0;
    for k in [0.0, 0.5, 1.5, 2.5] {
        // Fig. 5 and docs/claims.md R8 span τ = π … 4.75π; below π a κ = 2.5 rod
        // coils more than twice round a 2.5 cm circle and touches itself.
        let (r, cmd) = bisect(st, k, 0.01, (1.0, 5.0, st.tol_coarse), &[], Probes::Rest)?;
        unsettled += r.unsettled();
        // The energy jump across the departure bracket.
        let mut jump = String::new();
        if let Some((lo, hi)) = r.departure {
            let at = |t: f64| r.probes.iter().find(|p| p.tau_over_pi == t);
            if let (Some(l), Some(h)) = (at(lo), at(hi)) {
                jumps &= h.elastic > 2.0 * l.elastic;
                jump = format!(" (E {:.3} → {:.3})", l.elastic, h.elastic);
            }
        }
        parts.push(format!("κ={k}: {}{jump}", readings_text(&r)));
        let dep = r.tau_c_departure();
        let bound = match (r.departure, r.probes.first()) {
            (None, Some(p)) if p.departed && p.tau_over_pi == r.options.lo => Some(p.tau_over_pi),
            _ => None,
        };
        match (dep, bound) {
            (Some(tc), _) => tcs.push(Some(tc)),
            (None, Some(b)) => {
                bounded_only = true;
                tcs.push(Some(b));
            }
            (None, None) => tcs.push(None),
        }
        figures.push((format!("k{k}/tau_c/pi"), r.tau_c().unwrap_or(f64::NAN)));
        figures.push((format!("k{k}/departure/tau_c/pi"), dep.unwrap_or(f64::NAN)));
        cmds.push(cmd);
    }
    figures.push(("unsettled_probes".into(), unsettled as f64));
    let all: Option<Vec<f64>> = tcs.iter().copied().collect();
    let ordered = all
        .as_ref()
        .is_some_and(|v| v.windows(2).all(|w| w[1] <= w[0]));
    let verdict = match (ordered, jumps && !bounded_only) {
        (true, true) => Verdict::Reproduced,
        (true, false) | (false, true) if all.is_some() => Verdict::Partial,
        _ => Verdict::NotReproduced,
    };
    Ok(RowOut::new(
        "larger κ bifurcates at smaller τ; energy jumps at τc".into(),
        parts.join("; "),
        verdict,
        "departure τc non-increasing in κ (0, 0.5, 1.5, 2.5) and E(departed) > 2 E(relaxed) across each bracket (partial: ordered, but a jump is missing or a τc is only bounded above); probes to rest; the contact τc beside it".into(),
        cmds,
    )
    .with(figures))
}

fn r9(st: &Settings) -> Result<RowOut, StudyError> {
    let mus: Vec<f64> = match st.mode {
        Mode::Quick => vec![0.1, 1.0],
        Mode::Full => vec![0.01, 0.1, 1.0, 10.0, 100.0],
    };
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut ok = true;
    let mut figures = Vec::new();
    let mut rest_times = Vec::new();
    for mu in mus {
        let mut sets = vec![twist_set(4.0), format!("fluid.viscosity={mu}")];
        sets.extend(st.rest_sets(mu));
        let r = run(st, "loop", &sets, st.rest_end(mu, false), false)?;
        let n = r.summary.contacts.len();
        figures.push((format!("mu{mu}/time"), r.summary.time));
        if r.summary.settled == Some(true) {
            rest_times.push((mu, r.summary.time));
        }
        ok &= if mu < 1.0 { n == 1 } else { n >= 2 };
        figures.push((format!("mu{mu}/contact_sites"), n as f64));
        figures.push((format!("mu{mu}/log10_reynolds"), r.summary.reynolds.log10()));
        figures.push((
            format!("mu{mu}/settled"),
            (r.summary.settled == Some(true)) as u8 as f64,
        ));
        if r.summary.settled == Some(false) {
            let forecast = r.summary.settle_report.and_then(|s| s.projected_rest);
            figures.push((
                format!("mu{mu}/projected_rest"),
                forecast.unwrap_or(f64::NAN),
            ));
        }
        parts.push(format!(
            "μ={mu}: {}, writhe {:.3}, Re {:.2e}{}",
            describe_shape(r.summary.shape, &r.summary.contacts),
            r.summary.diagnostics.writhe.unwrap_or(f64::NAN),
            r.summary.reynolds,
            settle_text(&r.summary)
        ));
        cmds.push(r.command);
    }
    parts.push(rest_times_text(&rest_times));
    Ok(RowOut::new(
        "loop for μ < 1, plectoneme for μ ≥ 1; time to equilibrium grows with μ; Re ~1e3 → 1e-3".into(),
        parts.join("; "),
        Verdict::of(ok),
        "at rest (or the cap), one contact site for μ < 1 and >= 2 for μ >= 1; the time to rest and Re reported".into(),
        cmds,
    )
    .with(figures))
}

fn r10(st: &Settings) -> Result<RowOut, StudyError> {
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut t = Vec::new();
    let mut figures = Vec::new();
    // Fig. 8's τc, read as departure (the reading of Fig. 5, whose energies
    // it summarizes); contact beside it.
    for (k, mu) in [(0.0, 0.1), (0.0, 10.0), (1.5, 10.0)] {
        let (r, cmd) = bisect(st, k, mu, (1.0, 5.0, st.tol_coarse), &[], Probes::Rest)?;
        parts.push(format!("κ={k},μ={mu}: {}", readings_text(&r)));
        figures.push((
            format!("k{k}_mu{mu}/tau_c/pi"),
            r.tau_c().unwrap_or(f64::NAN),
        ));
        figures.push((
            format!("k{k}_mu{mu}/departure/tau_c/pi"),
            r.tau_c_departure().unwrap_or(f64::NAN),
        ));
        figures.push((
            format!("k{k}_mu{mu}/unsettled_probes"),
            r.unsettled() as f64,
        ));
        t.push(r.tau_c_departure());
        cmds.push(cmd);
    }
    let verdict = match (t[0], t[1], t[2]) {
        (Some(a), Some(b), Some(c)) if (2.7..=3.3).contains(&b) && b < a && c < b => {
            Verdict::Reproduced
        }
        (Some(a), Some(b), _) if b < a => Verdict::Partial,
        _ => Verdict::NotReproduced,
    };
    Ok(RowOut::new(
        "τc ≈ 3.8π at μ ≤ 0.1 dropping to ≈ 3π at large μ; smaller for larger κ".into(),
        parts.join("; "),
        verdict,
        "departure τc(κ=0, μ=10) in [2.7π, 3.3π], below τc(κ=0, μ=0.1), and τc(κ=1.5, μ=10) below it (partial: the drop only); probes to rest; the contact τc beside it".into(),
        cmds,
    )
    .with(figures))
}

fn r11(st: &Settings) -> Result<RowOut, StudyError> {
    let mus: Vec<f64> = match st.mode {
        Mode::Quick => vec![0.01, 0.1, 1.0],
        Mode::Full => vec![0.01, 0.1, 1.0, 10.0],
    };
    let mut rs = Vec::new();
    let mut ps = Vec::new();
    let mut figures = Vec::new();
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let tight = [format!("time.settle={HELIX_SETTLE_TOLERANCE}")];
    for mu in &mus {
        let (fit, shape, cmd) = helix_point(st, (1.0, 0.5, *mu), &tight, true)?;
        let (r, p) = fit
            .map(|f| (f.radius, f.rise_per_radian))
            .unwrap_or((f64::NAN, f64::NAN));
        rs.push(r);
        ps.push(p);
        figures.push((format!("mu{mu}/radius"), r));
        figures.push((format!("mu{mu}/pitch"), p));
        parts.push(format!("μ={mu}: {shape}; r {r:.4} p {p:.4}"));
        cmds.push(cmd);
    }
    let spread = |v: &[f64]| {
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(*x), b.max(*x))
            });
        (hi - lo) / (0.5 * (hi + lo))
    };
    let (sr, sp) = (spread(&rs), spread(&ps));
    parts.push(format!(
        "spread r {:.2} %, p {:.2} %",
        100.0 * sr,
        100.0 * sp
    ));
    let verdict = if sr <= 0.01 && sp <= 0.01 {
        Verdict::Reproduced
    } else if sr <= 0.05 && sp <= 0.05 {
        Verdict::Partial
    } else {
        Verdict::NotReproduced
    };
    Ok(RowOut::new(
        "helix r, p independent of μ within 1 % (κ = 1)".into(),
        parts.join("; "),
        verdict,
        "at rest (settle 1e-4, or the cap), spread (max-min)/mean of r and p <= 1 % at κ = 1, τ = 0.5π (partial: <= 5 %)".into(),
        cmds,
    )
    .with(figures))
}

/// Kernel width of the quick R12 (16/32/64 grids), cm.
const QUICK_R12_WIDTH: f64 = 0.625;

fn r12(st: &Settings) -> Result<RowOut, StudyError> {
    let grids = match st.mode {
        Mode::Quick => vec![16, 32, 64],
        Mode::Full => vec![64, 128, 256],
    };
    // The quick grids start at 16³ (h = 0.625 cm), too coarse for the
    // preset's c = 0.15625 cm: the quick row keeps the earlier c = 0.625 cm,
    // a regression check rather than the paper's numbers.
    let mut sets = match st.mode {
        Mode::Quick => vec![format!("kernel.width={QUICK_R12_WIDTH}")],
        Mode::Full => Vec::new(),
    };
    sets.extend(st.extra.iter().cloned());
    let o = ConvergeOptions {
        scene: "convergence".into(),
        sets,
        grids: grids.clone(),
        steps: Vec::new(),
        blobs: Vec::new(),
        time: Some(0.28),
        schemes: Vec::new(),
        kernel_cells: None,
    };
    let r = converge(&o, &mut |_| {})?;
    let ratios = r.ratios();
    let ok = ratios
        .iter()
        .all(|(c, _)| c.iter().all(|x| (1.7..=2.5).contains(x)));
    let text = ratios
        .iter()
        .map(|(c, t)| {
            format!(
                "ratios u {:.2}, v {:.2}, w {:.2} (total {:.2})",
                c[0], c[1], c[2], t
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    Ok(RowOut::new(
        "ratios 1.98, 2.02, 2.28 (64/128/256)".into(),
        format!(
            "{} grids {}: {text}",
            if st.mode == Mode::Quick {
                "reduced"
            } else {
                "paper"
            },
            grids
                .iter()
                .map(|g| g.to_string())
                .collect::<Vec<_>>()
                .join("/")
        ),
        Verdict::of(ok),
        format!(
            "every component ratio in [1.7, 2.5] (convergence preset: c = {} cm fixed, M and dt scaled from 120 and 0.001 s at 64³)",
            if st.mode == Mode::Quick { QUICK_R12_WIDTH } else { 0.15625 }
        ),
        vec![format!(
            "ibrod converge convergence --grids {} --until 0.28{}",
            grids
                .iter()
                .map(|g| g.to_string())
                .collect::<Vec<_>>()
                .join(","),
            if st.mode == Mode::Quick {
                format!(" --set kernel.width={QUICK_R12_WIDTH}")
            } else {
                String::new()
            }
        )],
    )
    .with(ratios.iter().enumerate().flat_map(|(i, (c, t))| {
        [
            (format!("{i}/ratio_u"), c[0]),
            (format!("{i}/ratio_v"), c[1]),
            (format!("{i}/ratio_w"), c[2]),
            (format!("{i}/ratio_total"), *t),
        ]
    })))
}

fn r13(st: &Settings) -> Result<RowOut, StudyError> {
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut fits = Vec::new();
    for l in [4.0, 6.0, 8.0] {
        // Same spacing as the mode's 6 cm rod.
        let m = ((st.points - 1) as f64 * l / 6.0).round() as usize + 1;
        let extra = vec![format!("rod.length={l}"), format!("rod.points={m}")];
        let (r, cmd) = bisect(
            st,
            0.0,
            0.01,
            (1.0, 8.0, st.tol_coarse),
            &extra,
            Probes::Fixed,
        )?;
        parts.push(format!("L={l}: {}", tc_text(&r)));
        if let Some(t) = r.tau_c() {
            fits.push((l, t * std::f64::consts::PI));
        }
        cmds.push(cmd);
    }
    let (r, cmd) = bisect(
        st,
        0.0,
        0.01,
        (1.0, 8.0, st.tol_coarse),
        &[format!("kernel.width={}", 2.0 * st.kernel_width)],
        Probes::Fixed,
    )?;
    parts.push(format!("c={}: {}", 2.0 * st.kernel_width, tc_text(&r)));
    cmds.push(cmd);
    let tc_thick = r.tau_c().map(|t| t * std::f64::consts::PI);
    let falls_with_l = fits.len() == 3 && fits.windows(2).all(|w| w[1].1 < w[0].1);
    // Least squares τc = C / L.
    let c = if fits.is_empty() {
        f64::NAN
    } else {
        fits.iter().map(|(l, t)| t / l).sum::<f64>()
            / fits.iter().map(|(l, _)| 1.0 / (l * l)).sum::<f64>()
    };
    let tc6 = fits.iter().find(|(l, _)| *l == 6.0).map(|x| x.1);
    let falls_with_c = matches!((tc_thick, tc6), (Some(a), Some(b)) if a < b);
    parts.push(format!("fit τc = C/L: C = {c:.3} (paper ≈ 9.3)"));
    let verdict = match (falls_with_l, falls_with_c) {
        (true, true) => Verdict::Reproduced,
        (false, false) => Verdict::NotReproduced,
        _ => Verdict::Partial,
    };
    Ok(RowOut::new(
        "τc ∝ 1/L (C ≈ 9.3); τc falls as c grows".into(),
        parts.join("; "),
        verdict,
        "τc decreasing in L (4, 6, 8 cm) and smaller at 2c than at c (partial: one of the two); C reported".into(),
        cmds,
    )
    .with(
        fits.iter()
            .map(|(l, t)| (format!("L{l}/tau_c/pi"), t / std::f64::consts::PI))
            .chain([
                ("c2/tau_c/pi".to_string(), tc_thick.unwrap_or(f64::NAN) / std::f64::consts::PI),
                ("C".to_string(), c),
            ]),
    ))
}

/// One row of the validation table: its id, the paper's claim in a line
/// (`docs/claims.md` states it in full with its criterion), whether the
/// quick mode runs it, and the function that runs it.
pub struct Row {
    /// `R1` … `R13`, `C1` … `C3`.
    pub id: &'static str,
    /// The claim, in a line.
    pub claim: &'static str,
    /// True when `--quick` runs it (`--full` runs every row).
    pub quick: bool,
    run: fn(&Settings) -> Result<RowOut, StudyError>,
}

impl Row {
    /// True when `mode` runs this row.
    pub fn in_mode(&self, mode: Mode) -> bool {
        mode == Mode::Full || self.quick
    }
}

const fn row(
    id: &'static str,
    claim: &'static str,
    quick: bool,
    run: fn(&Settings) -> Result<RowOut, StudyError>,
) -> Row {
    Row {
        id,
        claim,
        quick,
        run,
    }
}

/// Every row, in table order: what `ibrod validate` runs, `--rows` accepts,
/// shards split and a merge sorts by.
pub static ROWS: [Row; 16] = [
    row(
        "R1",
        "κ = 0, τ = 0: the perturbed rod relaxes to straight",
        true,
        r1,
    ),
    row(
        "R2",
        "κ > 0, τ = 0: the rod curls into a ring of radius 1/κ",
        true,
        r2,
    ),
    row(
        "R3",
        "κ = 0: the straight rod is stable below τc ≈ 3.8π",
        true,
        r3,
    ),
    row(
        "R4",
        "κ = 0, τ = 4π: one loop in the middle, elastic energy falling",
        true,
        r4,
    ),
    row(
        "R5",
        "larger τ: several buckling sites, a plectoneme",
        true,
        r5,
    ),
    row("R6", "κ = 1.5: stable helices below τc ≈ 2.75π", true, r6),
    row("R7", "helix radius and pitch follow eq. 23", true, r7),
    row(
        "R8",
        "larger κ bifurcates at smaller τ; the energy jumps",
        false,
        r8,
    ),
    row(
        "R9",
        "τ = 4π: a loop for μ < 1, a plectoneme for μ ≥ 1",
        true,
        r9,
    ),
    row("R10", "τc drops from ≈ 3.8π to ≈ 3π at large μ", false, r10),
    row(
        "R11",
        "helix radius and pitch independent of μ within 1 %",
        true,
        r11,
    ),
    row(
        "R12",
        "first-order convergence in space and time",
        true,
        r12,
    ),
    row("R13", "τc grows like 1/L and falls as c grows", false, r13),
    row(
        "C1",
        "a ring below Michell's threshold stays a circle",
        true,
        c1,
    ),
    row("C2", "Michell's threshold, 2.598 turns", true, c2),
    row("C3", "a ring at 5 turns coils with Lk conserved", true, c3),
];

/// The row with id `id` (case-insensitive, spaces trimmed), or the
/// refusal of `--rows` naming the rows there are.
pub fn find_row(id: &str) -> Result<&'static Row, StudyError> {
    let id = id.trim().to_uppercase();
    ROWS.iter()
        .find(|r| r.id == id)
        .ok_or_else(|| StudyError::BadFlag {
            flag: "--rows".into(),
            value: id,
            allowed: "rows are R1 … R13 and C1 … C3".into(),
        })
}

/// Runs one row.
pub fn run_row(st: &Settings, id: &str) -> Result<RowResult, StudyError> {
    let started = Instant::now();
    let r = find_row(id)?;
    let row = r.id;
    let out = (r.run)(st);
    // A run that fails even at a quarter of the step (or cannot write) is
    // this row's result, not the end of the table; user errors still stop.
    let out = match out {
        Err(StudyError::Sim(e)) => RowOut::new(
            String::new(),
            format!("a run failed: {e}"),
            Verdict::NotReproduced,
            String::new(),
            vec![format!("ibrod validate --rows {row}")],
        ),
        other => other?,
    };
    Ok(RowResult {
        row: row.into(),
        paper: out.paper,
        ibrod: out.ibrod,
        verdict: out.verdict,
        criterion: out.criterion,
        seconds: started.elapsed().as_secs_f64(),
        commands: out.commands,
        figures: out.figures,
    })
}

/// What R9's runs say of "time to equilibrium grows with μ": whether the
/// times of the runs that came to rest, `(μ, t)` in order of μ, grow; with
/// fewer than two at rest there is nothing to compare, and the text says so.
fn rest_times_text(rest_times: &[(f64, f64)]) -> String {
    let list = rest_times
        .iter()
        .map(|(mu, t)| format!("μ={mu}: {t:.0} s"))
        .collect::<Vec<_>>()
        .join(", ");
    match rest_times.len() {
        0 => "no run came to rest by its cap, so the time to rest is not measured".into(),
        1 => format!("only one run came to rest ({list}): no time to rest to compare"),
        _ => {
            let grows = rest_times.windows(2).all(|w| w[1].1 > w[0].1);
            format!(
                "time to rest {} with μ over the runs that came to rest ({list})",
                if grows { "grows" } else { "does not grow" }
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_full_probes_at_low_viscosity_run_as_long_as_the_fig8_maps() {
        // The Fig. 8 map's probes at μ < 1 run to 600 s (docs/validation.md,
        // "Figs. 5 and 8 at 64³"), by which its relaxed probes are at rest:
        // R6, R8 and R10 take the same cap, so that `--probes` shares them.
        let st = Settings::of(Mode::Full);
        for mu in [0.01, 0.1] {
            assert_eq!(st.rest_end(mu, true), 600.0, "μ = {mu}");
        }
        assert_eq!(st.rest_end(10.0, true), 2000.0);
    }

    #[test]
    fn r9_says_when_no_run_or_one_run_came_to_rest() {
        assert_eq!(
            rest_times_text(&[]),
            "no run came to rest by its cap, so the time to rest is not measured"
        );
        assert!(
            rest_times_text(&[(1.0, 160.0)]).starts_with("only one run came to rest (μ=1: 160 s)")
        );
        assert_eq!(
            rest_times_text(&[(0.01, 23.0), (1.0, 160.0)]),
            "time to rest grows with μ over the runs that came to rest (μ=0.01: 23 s, μ=1: 160 s)"
        );
        assert!(
            rest_times_text(&[(0.01, 50.0), (1.0, 20.0)]).starts_with("time to rest does not grow")
        );
    }

    #[test]
    fn the_rows_table_is_the_claims_tables_and_names_each_row_once() {
        let claims =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/claims.md"))
                .expect("docs/claims.md");
        let documented: Vec<&str> = claims
            .lines()
            .filter_map(|l| l.strip_prefix("| "))
            .filter_map(|l| l.split(" |").next())
            .filter(|id| {
                id.len() <= 3
                    && (id.starts_with('R') || id.starts_with('C'))
                    && id[1..].chars().all(|c| c.is_ascii_digit())
            })
            .collect();
        let ids: Vec<&str> = ROWS.iter().map(|r| r.id).collect();
        assert_eq!(ids, documented);
        assert_eq!(
            rows_of(Mode::Quick),
            ["R1", "R2", "R3", "R4", "R5", "R6", "R7", "R9", "R11", "R12", "C1", "C2", "C3"]
        );
        assert_eq!(rows_of(Mode::Full), ids);
        assert_eq!(find_row(" r10").map(|r| r.id).ok(), Some("R10"));
        assert_eq!(
            find_row("R14").err().map(|e| e.to_string()),
            Some("--rows R14: rows are R1 … R13 and C1 … C3".to_string())
        );
        assert!(ROWS.iter().all(|r| !r.claim.is_empty()));
    }

    #[test]
    fn a_row_line_reads_back_as_written_and_as_older_ibrods_wrote_it() {
        let row = RowResult {
            row: "R4".into(),
            paper: "p".into(),
            ibrod: "i".into(),
            verdict: Verdict::NotReproduced,
            criterion: "c".into(),
            seconds: 1.5,
            commands: vec!["ibrod run loop".into()],
            figures: vec![
                Figure {
                    name: "tau_c/pi".into(),
                    value: 3.75,
                },
                Figure {
                    name: "a".into(),
                    value: 1.0,
                },
            ],
        };
        let line = RowLine {
            id: "R4".into(),
            key: "k".into(),
            mode: Mode::Quick,
            extra: vec![],
            version: None,
            result: row.clone(),
        };
        let text = serde_json::to_string(&line).unwrap();
        assert!(text.contains(r#""verdict":"not reproduced""#), "{text}");
        assert!(text.contains(r#""mode":"quick""#), "{text}");
        assert!(
            text.contains(r#""figures":{"tau_c/pi":3.75,"a":1.0}"#),
            "{text}"
        );
        let back: RowLine = serde_json::from_str(&text).unwrap();
        assert_eq!(back, line);
        // Without figures, and a figure that was not finite.
        let old = r#"{"extra":[],"id":"R12","key":"f3","mode":"full","result":{"commands":[],"criterion":"c","ibrod":"i","paper":"p","row":"R12","seconds":41.5,"verdict":"partial"}}"#;
        let old: RowLine = serde_json::from_str(old).unwrap();
        assert_eq!(old.mode, Mode::Full);
        assert_eq!(old.result.verdict, Verdict::Partial);
        assert!(old.result.figures.is_empty());
        let nan = r#"{"commands":[],"criterion":"","ibrod":"","paper":"","row":"R1","seconds":1,"verdict":"reproduced","figures":{"x":null,"y":2}}"#;
        let r: RowResult = serde_json::from_str(nan).unwrap();
        assert_eq!(r.figures.len(), 1);
    }
}
