//! The settle rule (docs/method.md §7, "At rest") on rods made by hand: a
//! run whose shape decays settles once what is left is below the tolerance;
//! a rod at rest that drifts and turns as a whole settles as if it stood
//! still; a rod still coiling at a steady rate never settles.

use glam::{DMat3, DQuat, DVec3};
use ibrod::diagnostics::{rigid_motion, rod_writhe};
use ibrod::rod::energy::elastic_energy;
use ibrod::rod::loads::midpoint_triad;
use ibrod::rod::{Rod, RodLoads, RodMaterial};
use ibrod::settle::{SettleRule, SettleState};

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

/// Feeds the rule the elastic energy and writhe of `rod_at(t)` at the
/// window boundaries up to `t_max`; the time it settled at.
fn settle_time(m: &RodMaterial, rod_at: impl Fn(f64) -> Rod, t_max: f64) -> Option<f64> {
    let r0 = rod_at(0.0);
    let mut s = SettleState::start(energy(&r0, m), rod_writhe(&r0));
    while s.next_boundary(&RULE) <= t_max {
        let t = s.next_boundary(&RULE);
        let r = rod_at(t);
        if s.observe(&RULE, energy(&r, m), rod_writhe(&r)) {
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
