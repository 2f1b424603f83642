//! The settle rule (docs/method.md §7, "At rest") on rods made by hand: a
//! run whose shape decays settles once what is left is below the tolerance;
//! a rod at rest that drifts and turns as a whole settles as if it stood
//! still; a rod still coiling at a steady rate never settles. And on a real
//! run: a rod whose twist swings about its rest value is not at rest at the
//! turning point of the swing, where its elastic energy and writhe are
//! still; a checkpoint kept by the rule without the shape and the kinetic
//! energy still resumes.

use crate::common;
use glam::{DMat3, DQuat, DVec3};
use ibrod::checkpoint;
use ibrod::diagnostics::{rigid_motion, rod_writhe};
use ibrod::rod::energy::elastic_energy;
use ibrod::rod::loads::midpoint_triad;
use ibrod::rod::{Rod, RodLoads, RodMaterial};
use ibrod::run::{resumed_scene, run_scene, RunOptions};
use ibrod::scene::{Scene, ValidScene};
use ibrod::settle::{Sample, SettleRule, SettleState};
use ibrod::simulation::{CheckpointPlan, Schedule};
use std::path::Path;

const RULE: SettleRule = SettleRule {
    tolerance: 1e-3,
    window: 5.0,
};

/// The rod of `points` points over `length` cm whose discrete strains are
/// `omega` on every segment: the triads turn by `|Ω| ds` about the body axis
/// `Ω` from one point to the next, the points follow the midpoint `D3`.
fn rod_with_strains(points: usize, length: f64, omega: impl Fn(usize) -> DVec3) -> Rod {
    let ds = length / (points - 1) as f64;
    let mut positions = vec![DVec3::ZERO];
    let mut triads = vec![DMat3::IDENTITY];
    for k in 0..points - 1 {
        let w = omega(k);
        let turn = if w.length() > 0.0 {
            DMat3::from_axis_angle(w.normalize(), w.length() * ds)
        } else {
            DMat3::IDENTITY
        };
        let next = triads[k] * turn;
        let mid = midpoint_triad(&triads[k], &next);
        positions.push(positions[k] + ds * mid.z_axis);
        triads.push(next);
    }
    Rod {
        spacing: ds,
        closed: false,
        positions,
        triads,
    }
}

fn material(kappa: f64, tau: f64) -> RodMaterial {
    RodMaterial {
        intrinsic: DVec3::new(kappa, 0.0, tau),
        ..RodMaterial::default()
    }
}

fn energy(rod: &Rod, m: &RodMaterial) -> f64 {
    let mut loads = RodLoads::for_rod(rod);
    loads.compute(rod, m);
    elastic_energy(&loads, m, rod.spacing).total()
}

/// The rule's sample of `rod` at rest in still fluid.
fn sample<'a>(rod: &'a Rod, m: &RodMaterial) -> Sample<'a> {
    Sample {
        elastic: energy(rod, m),
        writhe: rod_writhe(rod),
        points: &rod.positions,
        kinetic: 0.0,
    }
}

/// Feeds the rule the elastic energy, writhe and points of `rod_at(t)` at
/// the window boundaries up to `t_max`; the time it settled at.
fn settle_time(m: &RodMaterial, rod_at: impl Fn(f64) -> Rod, t_max: f64) -> Option<f64> {
    let r0 = rod_at(0.0);
    let mut s = SettleState::start(&sample(&r0, m), 6.0);
    while s.next_boundary(&RULE) <= t_max {
        let t = s.next_boundary(&RULE);
        let r = rod_at(t);
        if s.observe(&RULE, &sample(&r, m)) {
            return Some(t);
        }
    }
    None
}

#[test]
fn a_bend_that_decays_settles_once_what_is_left_is_below_the_tolerance() {
    // A helix rod (κ = 1.5, τ = π) whose extra curvature decays like
    // e^{-t/T}: the elastic energy and the writhe both decay at T.
    let (kappa, tau, big_t) = (1.5, std::f64::consts::PI, 40.0);
    let m = material(kappa, tau);
    let rod_at = |t: f64| {
        let extra = 2.0 * (-t / big_t).exp();
        rod_with_strains(61, 6.0, |_| DVec3::new(kappa + extra, 0.0, tau))
    };
    let t = settle_time(&m, rod_at, 5000.0).expect("settles");
    // What is still ahead, of each quantity against its scale.
    let end = rod_at(1e6);
    let (e0, e_inf, wr_inf) = (energy(&rod_at(0.0), &m), energy(&end, &m), rod_writhe(&end));
    let left = |s: f64| {
        let r = rod_at(s);
        (
            (energy(&r, &m) - e_inf) / e0,
            (rod_writhe(&r) - wr_inf).abs() / wr_inf.abs().max(1.0),
        )
    };
    let (le, lw) = left(t);
    assert!(le <= 1e-3 && lw <= 1e-3, "left {le:e}, {lw:e} at {t}");
    // And it did not wait much longer than needed: by the first boundary
    // where both have less than ε/10 ahead, the rule has stopped.
    let late = (1..1000)
        .map(|n| n as f64 * RULE.window)
        .find(|&s| {
            let (a, b) = left(s);
            a <= 1e-4 && b <= 1e-4
        })
        .unwrap();
    assert!(
        t <= late,
        "settled at {t}, what is left was tiny from {late}"
    );
}

#[test]
fn a_rod_at_rest_that_drifts_and_turns_settles_as_if_it_stood_still() {
    // The eq. 23 helix, moving at 0.1 cm/s and turning at 0.05 rad/s:
    // every point moves a hundred times faster than a peak-speed rule of
    // 1e-3 cm/s allows, yet its shape does not change.
    let (kappa, tau) = (1.0, 0.5 * std::f64::consts::PI);
    let m = material(kappa, tau);
    let rest = rod_with_strains(61, 6.0, |_| DVec3::new(kappa, 0.0, tau));
    let (v, w) = (DVec3::new(0.1, -0.03, 0.02), DVec3::new(0.0, 0.05, 0.01));
    let rod_at = |t: f64| {
        let mut r = rest.clone();
        r.transform(DQuat::from_scaled_axis(w * t), v * t);
        r
    };
    // The rigid motion is all there is.
    let (a, b) = (rod_at(10.0), rod_at(10.01));
    let u: Vec<DVec3> = a
        .positions
        .iter()
        .zip(&b.positions)
        .map(|(p, q)| (*q - *p) / 0.01)
        .collect();
    let motion = rigid_motion(&a.positions, &u);
    assert!(motion.peak_speed > 0.1, "{}", motion.peak_speed);
    assert!(
        motion.deformation_speed < 1e-3 * motion.peak_speed,
        "{motion:?}"
    );
    // Two windows for the first ratio, then the confirming boundary.
    assert_eq!(settle_time(&m, rod_at, 1000.0), Some(3.0 * RULE.window));
}

#[test]
fn a_rod_still_coiling_at_a_steady_rate_does_not_settle() {
    // The rod's curvature grows by 1e-4 /cm a window without end: its
    // writhe and energy creep at a steady rate, each window's change far
    // below ε of their scale, and the rule never calls it at rest.
    let (kappa, tau) = (1.0, 0.5 * std::f64::consts::PI);
    let m = material(kappa, tau);
    let rod_at = |t: f64| {
        let k = kappa + 0.5 + 2e-5 * t;
        rod_with_strains(61, 6.0, |_| DVec3::new(k, 0.0, tau))
    };
    let r = (rod_at(0.0), rod_at(RULE.window));
    let dwr = (rod_writhe(&r.1) - rod_writhe(&r.0)).abs();
    assert!(dwr > 0.0 && dwr < 1e-3, "writhe change a window {dwr}");
    assert_eq!(settle_time(&m, rod_at, 2000.0), None);
}

/// The departure reading of critical-twist (a final elastic energy above
/// a fraction of `E_ref`) on rods made by hand: the eq. 23 helix has not
/// departed, the straight start and a helix bent in its middle have.
#[test]
fn the_departure_reading_tells_the_eq23_helix_from_a_rod_that_left_it() {
    use ibrod::study::critical::{departs, straight_energy, DEPARTURE};
    // Fig. 4's rod: κ = 1.5, τ = 2.5π, L = 6 cm.
    let (kappa, tau) = (1.5, 2.5 * std::f64::consts::PI);
    let material = RodMaterial {
        intrinsic: DVec3::new(kappa, 0.0, tau),
        ..RodMaterial::default()
    };
    let e_ref = straight_energy(&material, 6.0);
    let ratio = |rod: &Rod| {
        let mut loads = RodLoads::for_rod(rod);
        loads.compute(rod, &material);
        elastic_energy(&loads, &material, rod.spacing).total() / e_ref
    };
    let read = |rod: &Rod| departs(ratio(rod) * e_ref, e_ref, DEPARTURE);
    // The eq. 23 helix: its radius and pitch are κ/(κ²+τ²), τ/(κ²+τ²),
    // its energy the discretization's round-off of zero.
    let helix = rod_with_strains(241, 6.0, |_| DVec3::new(kappa, 0.0, tau));
    let fit = ibrod::diagnostics::fit_helix(&helix.positions).expect("a helix");
    let k2 = kappa * kappa + tau * tau;
    assert!((fit.radius / (kappa / k2) - 1.0).abs() < 1e-2, "{fit:?}");
    assert!(
        (fit.rise_per_radian / (tau / k2) - 1.0).abs() < 1e-2,
        "{fit:?}"
    );
    assert!(ratio(&helix) < 1e-3, "{}", ratio(&helix));
    assert!(!read(&helix));
    // The straight, untwisted start: E = E_ref.
    let straight = rod_with_strains(241, 6.0, |_| DVec3::ZERO);
    assert!((ratio(&straight) - 1.0).abs() < 1e-9);
    assert!(read(&straight));
    // The helix with its middle third bent 3 /cm more, as a rod that
    // has begun to loop: no contact, but not the helix either.
    let kinked = rod_with_strains(241, 6.0, |k| {
        let extra = if (80..160).contains(&k) { 3.0 } else { 0.0 };
        DVec3::new(kappa + extra, 0.0, tau)
    });
    assert!(ratio(&kinked) > 2.0 * DEPARTURE, "{}", ratio(&kinked));
    assert!(read(&kinked));
    // A rigid motion changes nothing.
    let mut moved = helix.clone();
    moved.transform(DQuat::from_rotation_y(0.7), DVec3::new(1.0, 2.0, -3.0));
    assert!(!read(&moved));
}

/// The straight preset (κ = 0, τ = π, μ = 0.01) at 16³ (c = h = 0.625 cm,
/// 24 points) under the settle rule with `sets`.
fn twisting(sets: &[&str]) -> ValidScene {
    let mut s = Scene::load("straight").expect("preset");
    for a in [
        "fluid.grid=16",
        "kernel.width=0.625",
        "rod.points=24",
        "time.settle=1e-3",
    ]
    .iter()
    .chain(sets)
    {
        s.set(a).unwrap_or_else(|e| panic!("{a}: {e}"));
    }
    s.validate().expect("valid")
}

/// A checkpoint written at the end of a run, to `path`.
fn at_the_end(path: &Path) -> Option<CheckpointPlan> {
    Some(CheckpointPlan {
        path: path.to_path_buf(),
        schedule: Schedule::Never,
        outputs: Vec::new(),
        summary_json: None,
    })
}

#[test]
fn a_rod_whose_twist_swings_is_not_at_rest_at_a_turning_point() {
    // The rod twists up towards its intrinsic three turns, overshoots to
    // 3.33 turns by 52 s and swings back below 2.9 by 90 s, the fluid
    // carrying the swing. About 80 s, at the swing's turning point, its
    // elastic energy and writhe are both still: watching them alone, the
    // rule called it at rest at 80 s, with the fluid's kinetic energy 1.8
    // times the elastic energy, which fell from 0.045 to 0.011 g cm²/s² in
    // the next 100 s.
    let scene = twisting(&["time.end=600"]);
    let dir = common::tempdir();
    let ck = dir.path().join("rest.ckpt");
    let opts = RunOptions {
        checkpoint: at_the_end(&ck),
        ..Default::default()
    };
    let (rest, _) = run_scene(&scene, &opts, None).expect("run to rest");
    let report = rest.settle_report.expect("a settle report");
    assert_eq!(rest.settled, Some(true), "{}", report.text());
    assert!(
        report.energy.still && report.writhe.still && report.shape.still && report.kinetic.low,
        "{}",
        report.text()
    );
    // Carried on 100 s with the rule off, it changes by no more than the
    // rule promised: its elastic energy by ε E(0), its twist by ε turns.
    let c = checkpoint::read(&ck).expect("checkpoint");
    let e0 = c
        .header
        .progress
        .settle
        .as_ref()
        .expect("settle state")
        .start_energy;
    let mut on = resumed_scene(&c, &ck).expect("scene");
    on.settle = None;
    let opts = RunOptions {
        resume: Some(c),
        until: Some(rest.time + 100.0),
        ..Default::default()
    };
    let (later, _) = run_scene(&on, &opts, None).expect("carried on");
    let (e, e_later) = (
        rest.energies.elastic.total(),
        later.energies.elastic.total(),
    );
    assert!(
        (e_later - e).abs() <= 1e-3 * e0,
        "at rest at {:.1} s with E = {e:.4e}, {e_later:.4e} 100 s later (E(0) = {e0:.4})",
        rest.time
    );
    let (tw, tw_later) = (rest.diagnostics.twist, later.diagnostics.twist);
    assert!(
        (tw_later - tw).abs() <= 1e-3 * tw.abs().max(1.0),
        "twist {tw:.6} turns at rest, {tw_later:.6} 100 s later"
    );
}

#[test]
fn a_checkpoint_kept_by_the_rule_of_energy_and_writhe_alone_resumes_afresh() {
    // A checkpoint of format version 2, whose settle state holds the
    // elastic energy and the writhe but no points and no kinetic energy:
    // it reads, and the resumed run starts the rule at its resume.
    let scene = twisting(&["time.end=60"]);
    let dir = common::tempdir();
    let ck = dir.path().join("new.ckpt");
    let opts = RunOptions {
        until: Some(20.0),
        checkpoint: at_the_end(&ck),
        ..Default::default()
    };
    run_scene(&scene, &opts, None).expect("first part");
    let bytes = std::fs::read(&ck).expect("checkpoint");
    let header_len = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
    let mut header: serde_json::Value =
        serde_json::from_slice(&bytes[20..20 + header_len]).expect("header");
    let settle = header["progress"]["settle"]
        .as_object_mut()
        .expect("settle");
    for key in ["shape", "points", "length", "kinetic"] {
        assert!(settle.remove(key).is_some(), "{key}");
    }
    let header = serde_json::to_vec(&header).unwrap();
    let mut old = checkpoint::MAGIC.to_vec();
    old.extend_from_slice(&2u32.to_le_bytes());
    old.extend_from_slice(&(header.len() as u64).to_le_bytes());
    old.extend_from_slice(&header);
    old.extend_from_slice(&bytes[20 + header_len..bytes.len() - 4]);
    let crc = crc32fast::hash(&old);
    old.extend_from_slice(&crc.to_le_bytes());
    let old_path = dir.path().join("old.ckpt");
    std::fs::write(&old_path, &old).unwrap();
    let c = checkpoint::read(&old_path).expect("a version-2 checkpoint reads");
    let kept = c.header.progress.settle.clone().expect("its settle state");
    assert!(kept.samples == 20 && kept.points.is_empty(), "{kept:?}");
    let resumed = resumed_scene(&c, &old_path).expect("scene");
    let opts = RunOptions {
        resume: Some(c),
        until: Some(30.0),
        ..Default::default()
    };
    let (s, _) = run_scene(&resumed, &opts, None).expect("resumed");
    let report = s.settle_report.expect("a settle report");
    // Ten windows since the resume, counted on from the twenty passed; too
    // few changes yet for the rule to call it still (it starts afresh).
    assert_eq!(s.settled, Some(false));
    assert_eq!(report.samples, 30, "{}", report.text());
}
