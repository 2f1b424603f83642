//! One probe: the run of one twist, its record, and the probe files
//! beside the checkpoints that let an interrupted study continue.

use super::{io, CriticalOptions};
use crate::error::StudyError;
use crate::run::{run_key, run_resumable, with_step_halving, RunOptions};
use crate::scene::Scene;
use crate::study::sweep::clean_number;
use crate::time_step::TimeStep;
use serde::{Deserialize, Serialize};

/// One run of the bisection (a JSON object of these fields in a result's
/// `probes`, and in a probe's `.probe.json` beside its checkpoint).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    /// τ/π.
    pub tau_over_pi: f64,
    /// Final shape class.
    pub shape: String,
    /// Number of contact sites.
    pub contacts: usize,
    /// True when the probe buckled in the contact reading.
    pub buckled: bool,
    /// True when the probe departed from the eq. 23 helix (the departure
    /// reading; false in results written before ibrod kept it).
    #[serde(default)]
    pub departed: bool,
    /// `E_ref`, the elastic energy of the straight untwisted start against
    /// the intrinsic strains, g cm²/s² (0 in older results).
    #[serde(default)]
    pub reference_energy: f64,
    /// With a settle rule: whether the probe came to rest before its cap.
    #[serde(default)]
    pub settled: Option<bool>,
    /// Final total energy (elastic + kinetic), g cm²/s².
    pub energy: f64,
    /// Final elastic energy, g cm²/s².
    pub elastic: f64,
    /// Simulated time reached, s.
    pub time: f64,
    /// Time step that held, s (the scene's, or a halving of it when the
    /// guard stopped the run at the scene's step; 0 for `auto`).
    pub time_step: f64,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// For a probe cut off by its cap: the settle rule's forecast of the
    /// time it would come to rest at the last decay ratios, s (absent when
    /// it came to rest, when a quantity was not decaying, and in results
    /// written before ibrod kept it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projected_rest: Option<f64>,
    /// Final total twist `Tw`, turns (absent in results of older ibrods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub twist: Option<f64>,
    /// Final writhe `Wr` (absent in results of older ibrods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub writhe: Option<f64>,
    /// Final contact sites (absent in results of older ibrods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_sites: Option<Vec<crate::diagnostics::ContactSite>>,
}

/// The scene of one probe.
pub fn probe_scene(o: &CriticalOptions, tau_over_pi: f64) -> Result<Scene, StudyError> {
    let mut s = Scene::load(&o.scene)?;
    for a in &o.sets {
        s.set(a)?;
    }
    s.set(&format!("rod.curvature=[{}, 0.0]", o.kappa))?;
    s.set(&format!("fluid.viscosity={}", o.viscosity))?;
    s.set(&format!("rod.twist={}pi", clean_number(tau_over_pi)))?;
    Ok(s)
}

impl Probe {
    /// The probe as JSON (its serde record).
    pub fn json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
}

/// `E_ref = ½ L (a1 κ1² + a2 κ2² + a3 τ²)`: the elastic energy of the
/// straight, untwisted rod against the scene's intrinsic strains (the start
/// of a probe, without its seed), g cm²/s².
pub fn reference_energy(scene: &crate::scene::ValidScene) -> f64 {
    straight_energy(&scene.model.material, scene.model.geometry.length)
}

/// `E_ref` of a rod of `material` and rest length `length`:
/// `½ L (a1 κ1² + a2 κ2² + a3 τ²)`.
pub fn straight_energy(material: &crate::rod::RodMaterial, length: f64) -> f64 {
    let k = material.intrinsic;
    0.5 * length
        * (material.bending_modulus[0] * k.x * k.x
            + material.bending_modulus[1] * k.y * k.y
            + material.twist_modulus * k.z * k.z)
}

/// The departure reading of one final state: true when its elastic energy
/// True when the ends of `scene`'s straight rod (κ = 0) hold its triads
/// at both ends, so that it cannot spin its twist out: its unbuckled state
/// is the straight twisted rod (elastic energy `E_ref`), not the
/// zero-energy helix, and the departure reading asks whether it is still
/// straight (Greenhill's problem, docs/ends.md).
pub fn holds_twist(scene: &crate::scene::ValidScene) -> bool {
    let m = &scene.model;
    m.ends.start.kind.holds_triad()
        && m.ends.end.kind.holds_triad()
        && m.material.intrinsic.x == 0.0
        && m.material.intrinsic.y == 0.0
        && !m.geometry.closed
}

/// `elastic` is above `departure` of `reference` (`E_ref`), i.e. the rod is
/// not the eq. 23 helix, whose elastic energy is zero.
pub fn departs(elastic: f64, reference: f64, departure: f64) -> bool {
    elastic > departure * reference
}

/// Runs one probe at τ = `tau_over_pi` π. With `o.checkpoints`, a probe
/// already finished is read back, and an interrupted one continues from its
/// checkpoint.
pub fn probe(o: &CriticalOptions, tau_over_pi: f64) -> Result<Probe, StudyError> {
    let scene = probe_scene(o, tau_over_pi)?.validate()?;
    let opts = RunOptions {
        until: o.until,
        interrupt: o.interrupt.clone(),
        ..Default::default()
    };
    let dir = o.checkpoints.as_deref();
    let done = dir.map(|d| d.join(format!("{}.probe.json", run_key(&scene, o.until))));
    if let Some(p) = done.as_ref().filter(|p| p.exists()) {
        let text = std::fs::read_to_string(p).map_err(|e| StudyError::Io {
            path: p.clone(),
            reason: crate::output::plain(&e),
        })?;
        // A probe file that does not read (cut short by a full disk, say)
        // is run again.
        if let Ok(probe) = serde_json::from_str::<Probe>(&text) {
            return Ok(probe);
        }
    }
    let every = Some(std::time::Duration::from_secs(60));
    let ((s, _), dt) = with_step_halving(&scene, |sc| run_resumable(sc, &opts, dir, every))?;
    if s.stopped_early.as_deref() == Some(crate::simulation::INTERRUPTED) {
        return Err(StudyError::Interrupted);
    }
    let reference_energy = reference_energy(&scene);
    let elastic = s.energies.elastic.total();
    let probe = Probe {
        tau_over_pi,
        shape: s.shape.name().into(),
        contacts: s.contacts.len(),
        buckled: s.shape.is_buckled(),
        departed: if holds_twist(&scene) {
            s.shape != crate::diagnostics::Shape::Straight
        } else {
            departs(elastic, reference_energy, o.departure)
        },
        reference_energy,
        settled: s.settled,
        energy: s.energies.total(),
        elastic,
        time: s.time,
        time_step: match dt {
            TimeStep::Fixed(dt) => dt,
            _ => 0.0,
        },
        wall_seconds: s.wall_seconds,
        projected_rest: match s.settled {
            Some(false) => s.settle_report.as_ref().and_then(|r| r.projected_rest),
            _ => None,
        },
        twist: Some(s.diagnostics.twist),
        writhe: s.diagnostics.writhe,
        contact_sites: Some(s.contacts.clone()),
    };
    if let Some(p) = &done {
        let text = serde_json::to_string(&probe).map_err(|e| io(p, e))?;
        std::fs::write(p, text).map_err(|e| StudyError::Io {
            path: p.clone(),
            reason: crate::output::plain(&e),
        })?;
    }
    Ok(probe)
}
