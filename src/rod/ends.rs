//! What holds, pulls and turns an open rod at its ends (docs/ends.md): end
//! conditions as stiff tether springs, end loads and a uniform body force,
//! each added to the rod's loads ([`RodLoads`]) so that every engine's fluid
//! feels them as it feels the rod's own elasticity.
//!
//! A held end point is pulled toward its target by the spring
//! `F = -k (X - X*)`; a clamped end triad is turned toward its target triad
//! by `N = -k_r θ`, where `θ` is the rotation vector of `D D*ᵀ` (the
//! immersed boundary method's usual tether, here on the triad as well).
//! Both are exact gradients of the spring energy
//! `V = ½ k |X - X*|² + ½ k_r |θ|²` (the torque with respect to a rotation of
//! the triad, as the rod's own torques are). A driven end's targets move:
//! the point at a constant velocity, the triad turned about the end's
//! initial tangent by a number of turns spread evenly over a time.

use super::contact::SelfContact;
use super::{Rod, RodLoads, RodMaterial};
use glam::{DMat3, DQuat, DVec3};
use std::f64::consts::TAU;

/// What holds one end.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EndKind {
    /// Nothing (the paper's free end, `F = N = 0` beyond it).
    #[default]
    Free,
    /// The point tethered to where it started; the triad free.
    Held,
    /// The point and the triad tethered to where they started.
    Clamped,
    /// The point and the triad tethered to targets that move: the point at
    /// [`EndCondition::speed`], the triad turned by [`EndCondition::turns`].
    Driven,
    /// The triad tethered to a target turned by [`EndCondition::turns`];
    /// the point free (the bead of magnetic tweezers, pulled by a force).
    Turned,
    /// As [`EndKind::Turned`], with the point held on the pulling axis and
    /// free along it (a bead too large for the rod to pass round, pulled
    /// by a force along the axis).
    Pulled,
}

impl EndKind {
    /// Every kind, in the order the scene file documents them.
    pub const ALL: [EndKind; 6] = [
        EndKind::Free,
        EndKind::Held,
        EndKind::Clamped,
        EndKind::Driven,
        EndKind::Turned,
        EndKind::Pulled,
    ];

    /// The scene-file names of the kinds.
    pub const NAMES: [&'static str; 6] = ["free", "held", "clamped", "driven", "turned", "pulled"];

    /// The scene-file name.
    pub fn name(&self) -> &'static str {
        Self::NAMES[*self as usize]
    }

    /// The kind of a scene-file name.
    pub fn from_name(name: &str) -> Option<EndKind> {
        EndKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// True when the end point is tethered.
    pub fn holds_position(&self) -> bool {
        matches!(self, EndKind::Held | EndKind::Clamped | EndKind::Driven)
    }

    /// True when the end triad is tethered.
    pub fn holds_triad(&self) -> bool {
        matches!(
            self,
            EndKind::Clamped | EndKind::Driven | EndKind::Turned | EndKind::Pulled
        )
    }

    /// True when the end point is held on the pulling axis (tethered, or
    /// pulled): with the strands' repulsion on, a plane across the axis
    /// there stands for the surface or the bead that holds it
    /// ([`SelfContact::walls`]).
    pub fn has_support(&self) -> bool {
        self.holds_position() || *self == EndKind::Pulled
    }

    /// True when the triad may be turned ([`EndCondition::turns`]).
    pub fn turns(&self) -> bool {
        matches!(self, EndKind::Driven | EndKind::Turned | EndKind::Pulled)
    }
}

/// The condition and loads of one end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndCondition {
    /// What holds it.
    pub kind: EndKind,
    /// Velocity of a driven end's target point, cm/s.
    pub speed: DVec3,
    /// Turns imposed on a driven, turned or pulled end's triad, counted positive
    /// when they add twist to the rod (about the outward tangent at the
    /// last point, the inward one at the first).
    pub turns: f64,
    /// The time over which [`EndCondition::turns`] are imposed at a steady
    /// rate, s (zero: at once).
    pub turn_time: f64,
    /// Force applied to the end point, dyn (g cm/s²).
    pub force: DVec3,
    /// Torque applied to the end triad, dyn cm (g cm²/s²).
    pub torque: DVec3,
    /// The loads rise linearly from zero over this time, s (zero: constant).
    pub ramp: f64,
}

impl Default for EndCondition {
    /// A free, unloaded end (the scene schema's defaults: turns, if set,
    /// over one second).
    fn default() -> Self {
        EndCondition {
            kind: EndKind::Free,
            speed: DVec3::ZERO,
            turns: 0.0,
            turn_time: 1.0,
            force: DVec3::ZERO,
            torque: DVec3::ZERO,
            ramp: 0.0,
        }
    }
}

impl EndCondition {
    /// The turns imposed by time `t`, turns.
    pub fn turns_at(&self, t: f64) -> f64 {
        if !self.kind.holds_triad() || self.turns == 0.0 {
            0.0
        } else if self.turn_time <= 0.0 {
            self.turns
        } else {
            self.turns * (t / self.turn_time).clamp(0.0, 1.0)
        }
    }

    /// The fraction of the loads applied at time `t`.
    pub fn load_level(&self, t: f64) -> f64 {
        if self.ramp <= 0.0 {
            1.0
        } else {
            (t / self.ramp).clamp(0.0, 1.0)
        }
    }

    /// True when the end is free and unloaded.
    fn is_free(&self) -> bool {
        self.kind == EndKind::Free && self.force == DVec3::ZERO && self.torque == DVec3::ZERO
    }
}

/// The end conditions and loads of an open rod (`[ends]` in a scene).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ends {
    /// The end at point 0.
    pub start: EndCondition,
    /// The end at point `M - 1`.
    pub end: EndCondition,
    /// Uniform body force per unit length, dyn/cm.
    pub body_force: DVec3,
    /// Tether stiffness `k` of a held point, dyn/cm; `None`: the rod's
    /// largest force modulus over the spacing, `max(b) / ds` ([`Ends::stiffness`]).
    pub stiffness: Option<f64>,
    /// Tether stiffness `k_r` of a clamped triad, dyn cm/rad; `None`: the
    /// rod's largest moment modulus over the spacing, `max(a) / ds`.
    pub rotational_stiffness: Option<f64>,
    /// Contact diameter of the strands' repulsion, cm (0: strands pass
    /// through each other, the paper's rod; [`super::contact`]).
    pub contact_diameter: f64,
    /// Stiffness of one pair of touching segments, dyn/cm; `None`: the
    /// tether's default, `max(b) / ds` ([`Ends::contact`]).
    pub contact_stiffness: Option<f64>,
}

impl Ends {
    /// True when both ends are free and nothing loads the rod: the paper's
    /// rod, whose loads are its elasticity alone.
    pub fn is_free(&self) -> bool {
        self.start.is_free()
            && self.end.is_free()
            && self.body_force == DVec3::ZERO
            && self.contact_diameter == 0.0
    }

    /// True when some end is tethered.
    pub fn has_tethers(&self) -> bool {
        [self.start, self.end]
            .iter()
            .any(|c| c.kind != EndKind::Free)
    }

    /// `(k, k_r)`: the tether stiffnesses for `material` at spacing `ds`.
    /// The defaults are the stiffness of one segment of the rod in
    /// stretch (`b / ds`) and in bending or twist (`a / ds`), so a tethered
    /// end point is held as firmly as an interior point is by its
    /// neighbours and the stable time step stays that of the rod: a held
    /// point is displaced by `|F| ds / b` under a force `F`, the rod's
    /// strain at that force times one spacing.
    pub fn stiffness(&self, material: &RodMaterial, ds: f64) -> (f64, f64) {
        let b = material.force_moduli().max_element();
        let a = material.moment_moduli().max_element();
        (
            self.stiffness.unwrap_or(b / ds),
            self.rotational_stiffness.unwrap_or(a / ds),
        )
    }

    /// The stiffness of the strands' repulsion for `material` at spacing
    /// `ds`, dyn/cm ([`Ends::contact_stiffness`] or `max(b) / ds`).
    pub fn contact_stiffness(&self, material: &RodMaterial, ds: f64) -> f64 {
        let b = material.force_moduli().max_element();
        self.contact_stiffness.unwrap_or(b / ds)
    }

    /// The strands' repulsion for `material` at spacing `ds` (off when
    /// [`Ends::contact_diameter`] is 0). Its default stiffness is a held
    /// point's: a pair pressed together by a force `F` overlaps by
    /// `|F| ds / b`.
    /// The planes at the ends are for the pulling axis `axis`.
    pub fn contact(&self, material: &RodMaterial, ds: f64, axis: DVec3) -> SelfContact {
        let wall = |c: &EndCondition, n: DVec3| c.kind.has_support().then_some(n);
        SelfContact {
            diameter: self.contact_diameter,
            stiffness: self.contact_stiffness(material, ds),
            walls: [wall(&self.start, axis), wall(&self.end, -axis)],
        }
    }
}

/// The external loads on one end point at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EndLoad {
    /// The tether's force on the point, dyn.
    pub tether_force: DVec3,
    /// The tether's torque on the triad, dyn cm.
    pub tether_torque: DVec3,
    /// The applied force, dyn.
    pub force: DVec3,
    /// The applied torque, dyn cm.
    pub torque: DVec3,
}

impl EndLoad {
    /// Tether and applied force, dyn.
    pub fn total_force(&self) -> DVec3 {
        self.tether_force + self.force
    }

    /// Tether and applied torque, dyn cm.
    pub fn total_torque(&self) -> DVec3 {
        self.tether_torque + self.torque
    }
}

/// The loads on both ends at one instant and the tethers' energy.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EndLoads {
    /// At point 0.
    pub start: EndLoad,
    /// At point `M - 1`.
    pub end: EndLoad,
    /// `V = Σ ½ k |X - X*|² + ½ k_r |θ|²`, g cm²/s².
    pub tether_energy: f64,
}

/// Where one end started: the targets at time zero.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Anchor {
    position: DVec3,
    triad: DMat3,
    /// The axis a positive turn rotates the triad about: the outward
    /// tangent (`D3` at the last point, `-D3` at the first).
    turn_axis: DVec3,
}

/// The ends of one rod at its start: its conditions, their targets and
/// stiffnesses. Built once from the initial rod; applies the end loads to
/// the rod's loads and measures their work.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndTethers {
    ends: Ends,
    free: bool,
    stiffness: f64,
    rotational_stiffness: f64,
    start: Anchor,
    end: Anchor,
    /// The pulling axis: the initial end-to-end direction.
    axis: DVec3,
    /// Body force per point: `f ds` (half at the end points).
    body_per_point: DVec3,
    /// The strands' repulsion.
    contact: SelfContact,
}

/// The end points and triads and the body-weighted sum of the points of
/// one rod state: what the loads' work over a step needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndSnapshot {
    /// Time, s.
    pub time: f64,
    /// `X_0`, `X_{M-1}`.
    pub positions: [DVec3; 2],
    /// `D_0`, `D_{M-1}`.
    pub triads: [DMat3; 2],
    /// `Σ w_k X_k` with the body force's weights (`½` at the ends), cm.
    pub weighted_sum: DVec3,
    /// The loads there.
    pub loads: EndLoads,
}

/// The rotation vector `θ` (axis times angle, `|θ| ≤ π`) of the rotation
/// matrix `r`.
fn rotation_vector(r: DMat3) -> DVec3 {
    let mut q = DQuat::from_mat3(&r);
    if q.w < 0.0 {
        q = -q;
    }
    q.to_scaled_axis()
}

impl EndTethers {
    /// The tethers of `ends` for the initial rod `rod` of `material`. A
    /// closed rod has no ends: its tethers are always free.
    pub fn new(ends: Ends, rod: &Rod, material: &RodMaterial) -> Self {
        let m = rod.n_points();
        let anchor = |k: usize, sign: f64| Anchor {
            position: rod.positions[k],
            triad: rod.triads[k],
            turn_axis: sign * rod.triads[k].z_axis,
        };
        let chord = rod.positions[m - 1] - rod.positions[0];
        let axis = chord.try_normalize().unwrap_or(DVec3::Z);
        let (stiffness, rotational_stiffness) = ends.stiffness(material, rod.spacing);
        EndTethers {
            free: ends.is_free() || rod.closed,
            ends,
            stiffness,
            rotational_stiffness,
            start: anchor(0, -1.0),
            end: anchor(m - 1, 1.0),
            axis,
            body_per_point: ends.body_force * rod.spacing,
            contact: ends.contact(material, rod.spacing, axis),
        }
    }

    /// True when nothing holds or loads the rod (the loads are the rod's
    /// elasticity alone, bit for bit).
    pub fn is_free(&self) -> bool {
        self.free
    }

    /// The conditions.
    pub fn ends(&self) -> &Ends {
        &self.ends
    }

    /// The strands' repulsion in use.
    pub fn contact(&self) -> &SelfContact {
        &self.contact
    }

    /// `(k, k_r)` in use, dyn/cm and dyn cm/rad.
    pub fn stiffnesses(&self) -> (f64, f64) {
        (self.stiffness, self.rotational_stiffness)
    }

    /// The pulling axis: the rod's initial end-to-end direction (unit).
    pub fn axis(&self) -> DVec3 {
        self.axis
    }

    /// The turns imposed on both ends by time `t` (the linking number they
    /// add), turns.
    pub fn imposed_turns(&self, t: f64) -> f64 {
        self.ends.start.turns_at(t) + self.ends.end.turns_at(t)
    }

    /// The end-to-end extension `(X_{M-1} - X_0) · e` along the pulling
    /// axis, cm.
    pub fn extension(&self, rod: &Rod) -> f64 {
        (rod.positions[rod.n_points() - 1] - rod.positions[0]).dot(self.axis)
    }

    /// The target point and triad of one end at time `t`.
    fn target(anchor: &Anchor, c: &EndCondition, t: f64) -> (DVec3, DMat3) {
        let mut x = anchor.position;
        if c.kind == EndKind::Driven {
            x += c.speed * t;
        }
        let turns = c.turns_at(t);
        let d = if turns == 0.0 {
            anchor.triad
        } else {
            DMat3::from_axis_angle(anchor.turn_axis, TAU * turns) * anchor.triad
        };
        (x, d)
    }

    /// The loads on one end of state (`x`, `d`) at time `t`, and its tether
    /// energy.
    fn end_load(
        &self,
        anchor: &Anchor,
        c: &EndCondition,
        x: DVec3,
        d: DMat3,
        t: f64,
    ) -> (EndLoad, f64) {
        let (xt, dt) = Self::target(anchor, c, t);
        let mut load = EndLoad::default();
        let mut energy = 0.0;
        if c.kind.holds_position() {
            let dx = x - xt;
            load.tether_force = -self.stiffness * dx;
            energy += 0.5 * self.stiffness * dx.length_squared();
        } else if c.kind == EndKind::Pulled {
            // Off the axis through the target only.
            let dx = x - xt;
            let off = dx - dx.dot(self.axis) * self.axis;
            load.tether_force = -self.stiffness * off;
            energy += 0.5 * self.stiffness * off.length_squared();
        }
        if c.kind.holds_triad() {
            let theta = rotation_vector(d * dt.transpose());
            load.tether_torque = -self.rotational_stiffness * theta;
            energy += 0.5 * self.rotational_stiffness * theta.length_squared();
        }
        let level = c.load_level(t);
        load.force = level * c.force;
        load.torque = level * c.torque;
        (load, energy)
    }

    /// The loads on both ends of `rod` at time `t`.
    pub fn loads(&self, rod: &Rod, t: f64) -> EndLoads {
        let m = rod.n_points();
        let (start, e0) = self.end_load(
            &self.start,
            &self.ends.start,
            rod.positions[0],
            rod.triads[0],
            t,
        );
        let (end, e1) = self.end_load(
            &self.end,
            &self.ends.end,
            rod.positions[m - 1],
            rod.triads[m - 1],
            t,
        );
        EndLoads {
            start,
            end,
            tether_energy: e0 + e1,
        }
    }

    /// Adds the end loads, the body force and the strands' repulsion at
    /// time `t` to `loads`, the
    /// elastic loads of `rod` (the force and torque each point applies to
    /// the fluid are then every force and torque on it). Nothing when the
    /// rod is free.
    pub fn apply(&self, rod: &Rod, t: f64, loads: &mut RodLoads) {
        if self.free {
            return;
        }
        let m = rod.n_points();
        let ends = self.loads(rod, t);
        loads.force[0] += ends.start.total_force();
        loads.torque[0] += ends.start.total_torque();
        loads.force[m - 1] += ends.end.total_force();
        loads.torque[m - 1] += ends.end.total_torque();
        if self.body_per_point != DVec3::ZERO {
            for (k, g) in loads.force.iter_mut().enumerate() {
                let w = if k == 0 || k == m - 1 { 0.5 } else { 1.0 };
                *g += w * self.body_per_point;
            }
        }
        self.contact.add_forces(rod, &mut loads.force);
    }

    /// What [`EndTethers::work`] needs of the state `rod` at time `t`.
    pub fn snapshot(&self, rod: &Rod, t: f64) -> EndSnapshot {
        let m = rod.n_points();
        let weighted_sum = if self.body_per_point == DVec3::ZERO {
            DVec3::ZERO
        } else {
            let all: DVec3 = rod.positions.iter().sum();
            all - 0.5 * (rod.positions[0] + rod.positions[m - 1])
        };
        EndSnapshot {
            time: t,
            positions: [rod.positions[0], rod.positions[m - 1]],
            triads: [rod.triads[0], rod.triads[m - 1]],
            weighted_sum,
            loads: self.loads(rod, t),
        }
    }

    /// The work done on the rod from state `a` to state `b` by the applied
    /// loads, the body force and the moving targets of the tethers
    /// (trapezoidal in time), g cm²/s². With it the energy budget reads
    /// `Δ(E_elastic + E_kinetic + V) = W - ∫ dissipation`.
    pub fn work(&self, a: &EndSnapshot, b: &EndSnapshot) -> f64 {
        let mut w = self.body_per_point.dot(b.weighted_sum - a.weighted_sum);
        let sides = [
            (&self.start, &self.ends.start, a.loads.start, b.loads.start),
            (&self.end, &self.ends.end, a.loads.end, b.loads.end),
        ];
        for (i, (anchor, c, la, lb)) in sides.into_iter().enumerate() {
            // Applied loads on the moving end.
            let dx = b.positions[i] - a.positions[i];
            let turn = rotation_vector(b.triads[i] * a.triads[i].transpose());
            w += 0.5 * (la.force + lb.force).dot(dx) + 0.5 * (la.torque + lb.torque).dot(turn);
            // Moving targets: the tether's force times the target's motion.
            let (xa, da) = Self::target(anchor, c, a.time);
            let (xb, db) = Self::target(anchor, c, b.time);
            w += 0.5 * (la.tether_force + lb.tether_force).dot(xb - xa);
            w += 0.5
                * (la.tether_torque + lb.tether_torque).dot(rotation_vector(db * da.transpose()));
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rod::initial::perturbed_straight;

    fn clamped_both() -> Ends {
        Ends {
            start: EndCondition {
                kind: EndKind::Clamped,
                ..Default::default()
            },
            end: EndCondition {
                kind: EndKind::Driven,
                speed: DVec3::new(0.1, 0.0, 0.3),
                turns: 1.5,
                turn_time: 2.0,
                force: DVec3::new(0.0, 0.2, 1.0),
                torque: DVec3::new(0.1, 0.0, 0.0),
                ramp: 1.0,
            },
            body_force: DVec3::new(0.0, 0.0, -0.3),
            ..Default::default()
        }
    }

    fn moved_rod() -> Rod {
        let mut rod = perturbed_straight(3.0, 12, 0.01, DVec3::splat(5.0));
        let q = DQuat::from_scaled_axis(DVec3::new(0.2, -0.1, 0.4));
        rod.positions[0] += DVec3::new(0.01, -0.02, 0.03);
        rod.triads[0] = DMat3::from_quat(q) * rod.triads[0];
        rod.positions[11] += DVec3::new(-0.02, 0.01, 0.02);
        rod.triads[11] = DMat3::from_quat(q.inverse()) * rod.triads[11];
        rod
    }

    /// The tethers' force and torque are minus the gradient of their energy
    /// (the torque for a rotation applied to the triad from the left).
    #[test]
    fn tether_loads_are_minus_the_energy_gradient() {
        let rod0 = perturbed_straight(3.0, 12, 0.01, DVec3::splat(5.0));
        let tethers = EndTethers::new(clamped_both(), &rod0, &RodMaterial::default());
        let rod = moved_rod();
        let t = 0.7;
        let loads = tethers.loads(&rod, t);
        let energy = |r: &Rod| tethers.loads(r, t).tether_energy;
        let eps = 1e-6;
        for (k, load) in [(0, loads.start), (11, loads.end)] {
            for d in 0..3 {
                let mut e = DVec3::ZERO;
                e[d] = eps;
                let (mut p, mut n) = (rod.clone(), rod.clone());
                p.positions[k] += e;
                n.positions[k] -= e;
                let grad = (energy(&p) - energy(&n)) / (2.0 * eps);
                assert!((load.tether_force[d] + grad).abs() < 1e-6, "F {k} {d}");
                let (mut p, mut n) = (rod.clone(), rod.clone());
                p.triads[k] = DMat3::from_quat(DQuat::from_scaled_axis(e)) * p.triads[k];
                n.triads[k] = DMat3::from_quat(DQuat::from_scaled_axis(-e)) * n.triads[k];
                let grad = (energy(&p) - energy(&n)) / (2.0 * eps);
                assert!(
                    (load.tether_torque[d] + grad).abs() < 1e-6,
                    "N {k} {d}: {} vs {}",
                    load.tether_torque[d],
                    -grad
                );
            }
        }
    }

    /// A free rod's loads are untouched; a loaded rod's gain exactly the
    /// end loads and the body force `f L`.
    #[test]
    fn apply_adds_the_end_loads_and_the_body_force() {
        let rod = moved_rod();
        let mat = RodMaterial::default();
        let mut base = RodLoads::for_rod(&rod);
        base.compute(&rod, &mat);
        let free = EndTethers::new(Ends::default(), &rod, &mat);
        let mut loads = base.clone();
        free.apply(&rod, 0.3, &mut loads);
        assert_eq!(loads.force, base.force);
        assert_eq!(loads.torque, base.torque);
        let ends = clamped_both();
        let tethers = EndTethers::new(ends, &rod, &mat);
        tethers.apply(&rod, 0.3, &mut loads);
        let e = tethers.loads(&rod, 0.3);
        let added: DVec3 = loads
            .force
            .iter()
            .zip(&base.force)
            .map(|(a, b)| *a - *b)
            .sum();
        let want = e.start.total_force() + e.end.total_force() + ends.body_force * rod.length();
        assert!((added - want).length() < 1e-12, "{added} vs {want}");
        assert_eq!(loads.torque[0] - base.torque[0], e.start.total_torque());
        assert!(
            (e.end.force - 0.3 * ends.end.force).length() < 1e-15,
            "ramped"
        );
    }

    /// The targets: a driven end's point moves at its speed and its triad
    /// turns about the outward tangent by the imposed turns, held after
    /// the turning time.
    #[test]
    fn driven_targets_move_and_turn() {
        let rod = perturbed_straight(3.0, 12, 0.0, DVec3::splat(5.0));
        let ends = clamped_both();
        let tethers = EndTethers::new(ends, &rod, &RodMaterial::default());
        assert_eq!(tethers.imposed_turns(1.0), 0.75);
        assert_eq!(tethers.imposed_turns(5.0), 1.5);
        let (x, d) = EndTethers::target(&tethers.end, &ends.end, 0.5);
        assert!((x - rod.positions[11] - 0.5 * ends.end.speed).length() < 1e-15);
        let turn = rotation_vector(d * rod.triads[11].transpose());
        let want = rod.triads[11].z_axis * (TAU * 0.375);
        assert!((turn - want).length() < 1e-12, "{turn} vs {want}");
    }
}
