//! What a merge of a map's or a scan's shards compares: the settings every
//! pair or point of one study shares, written with each of its records, so
//! that a merge never joins the shards of two studies
//! ([`crate::study::results::read_shards`]).

use super::CriticalOptions;
use crate::error::StudyError;
use crate::scene::Scene;
use crate::study::results::{compared_scene, named_end_time, named_scene, unrecorded_settings};
use crate::study::sweep::clean_number;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The scene keys a map or a scan varies (κ, μ, τ): compared as the lists
/// of the study, not as a scene's value.
const VARIED: [&str; 3] = ["rod.curvature", "fluid.viscosity", "rod.twist"];

/// How a study chose its twists.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Twists {
    /// A bisection over `[lo, hi]` to `tol`, units of π.
    Bisection {
        /// `--lo`, units of π.
        lo: f64,
        /// `--hi`, units of π.
        hi: f64,
        /// `--tol`, units of π.
        tol: f64,
    },
    /// A probe at each of these twists, units of π (`--scan`).
    Scan(Vec<f64>),
}

/// The settings of a critical-twist study, written with each of its
/// records.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriticalSettings {
    /// The probes' scene after `--set`, by the keys that differ from Table
    /// I's defaults, κ, μ, τ and `time.end` left out (the engine, the
    /// scheme, the grid are among them).
    pub scene: BTreeMap<String, String>,
    /// `--kappa`, 1/cm, in order.
    pub kappas: Vec<f64>,
    /// `--viscosity`, g/(cm s), in order.
    pub viscosities: Vec<f64>,
    /// The bracket or the scan's list.
    pub twists: Twists,
    /// The end time (the cap) of every probe, s (`--until`, or `time.end`).
    pub end_time: f64,
    /// The departure reading's threshold, a fraction of `E_ref`.
    pub departure: f64,
    /// ibrod's version.
    pub version: String,
}

fn list(v: &[f64], unit: &str) -> String {
    v.iter()
        .map(|x| format!("{}{unit}", clean_number(*x)))
        .collect::<Vec<_>>()
        .join(",")
}

impl CriticalSettings {
    /// The settings of a study of the pairs `kappas` × `viscosities`
    /// sharing the options `base`, at `twists`.
    pub fn of(
        base: &CriticalOptions,
        kappas: &[f64],
        viscosities: &[f64],
        twists: Twists,
    ) -> Result<CriticalSettings, StudyError> {
        let mut s = Scene::load(&base.scene)?;
        for a in &base.sets {
            s.set(a)?;
        }
        let (scene, end_time) = compared_scene(&s, &VARIED, base.until);
        Ok(CriticalSettings {
            scene,
            kappas: kappas.to_vec(),
            viscosities: viscosities.to_vec(),
            twists,
            end_time,
            departure: base.departure,
            version: env!("CARGO_PKG_VERSION").to_string(),
        })
    }

    /// The settings a record names ([`CriticalSettings::named`]), or none
    /// for a line of an older ibrod, which recorded none.
    pub fn of_record(settings: Option<&CriticalSettings>) -> Vec<(String, String)> {
        settings.map_or_else(unrecorded_settings, CriticalSettings::named)
    }

    /// As (name, value) texts for a merge
    /// ([`crate::study::results::ResultLine::settings`]), most telling
    /// first: the pairs, the twists, the end time, the departure
    /// threshold, every scene key but κ, μ, τ and `time.end` (a key at its
    /// default named by its default), the version.
    pub fn named(&self) -> Vec<(String, String)> {
        let mut out = vec![
            ("--kappa".to_string(), list(&self.kappas, "")),
            ("--viscosity".to_string(), list(&self.viscosities, "")),
        ];
        match &self.twists {
            Twists::Bisection { lo, hi, tol } => {
                for (flag, v) in [("--lo", lo), ("--hi", hi), ("--tol", tol)] {
                    out.push((flag.to_string(), list(&[*v], "pi")));
                }
            }
            Twists::Scan(taus) => out.push(("--scan".to_string(), list(taus, "pi"))),
        }
        out.push(named_end_time(self.end_time));
        out.push(("--departure".to_string(), format!("{}", self.departure)));
        out.extend(named_scene(&self.scene, &VARIED));
        out.push(("ibrod version".to_string(), self.version.clone()));
        out
    }
}
