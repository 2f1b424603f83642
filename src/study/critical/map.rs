//! The κ × μ map (paper Fig. 8): one bisection a pair, spread over
//! shards, its results file and the merge of its shards.

use super::{
    critical_twist, io, probe_scene, CriticalOptions, CriticalResult, CriticalSettings, Probe,
    Twists,
};
use crate::error::StudyError;
use crate::run::run_key;
use crate::study::results::{append_result, read_results, read_shards, read_studies, ResultLine};
use crate::study::sweep::checkpoint_dir;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

/// One line of a critical-twist results file: a (κ, μ) pair's bisection
/// with the pair's index, its id and the key of its settings.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PairRecord {
    /// Index of the pair in the map (κ outer, μ inner).
    pub pair: usize,
    /// `kappa=…,viscosity=…`.
    pub id: String,
    /// [`pair_key`] of the settings.
    pub key: String,
    /// The bisection.
    pub result: CriticalResult,
    /// The map's settings (absent in lines of older ibrods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings: Option<CriticalSettings>,
}

impl ResultLine for PairRecord {
    const WHAT: &'static str = "critical-twist result";
    fn id(&self) -> &str {
        &self.id
    }
    /// A pair and its settings: a merge of several maps made with other
    /// settings on purpose ([`merge_map_studies`]) keeps each.
    fn merge_id(&self) -> String {
        format!("{} {}", self.id, self.key)
    }
    fn settings(&self) -> Vec<(String, String)> {
        CriticalSettings::of_record(self.settings.as_ref())
    }
}

/// The id of a (κ, μ) pair in a results file.
pub fn pair_id(o: &CriticalOptions) -> String {
    format!("kappa={},viscosity={}", o.kappa, o.viscosity)
}

/// A map of critical twists over (κ, μ) pairs (paper Fig. 8): the study
/// `ibrod critical-twist` runs, one bisection per pair, κ outer.
#[derive(Clone, Debug)]
pub struct CriticalMap {
    /// Options shared by every pair (their `kappa`, `viscosity` are replaced).
    pub base: CriticalOptions,
    /// Curvatures κ, 1/cm.
    pub kappas: Vec<f64>,
    /// Viscosities μ, g/(cm s).
    pub viscosities: Vec<f64>,
    /// `(I, N)`: run only pairs with `index % N == I`.
    pub shard: (usize, usize),
    /// JSON-lines results file: pairs found there with the same settings are
    /// not run again; finished pairs are appended. Probes keep checkpoints
    /// and results in `OUT.checkpoints/`.
    pub out: Option<PathBuf>,
    /// Where probes keep their checkpoints and results instead of
    /// `OUT.checkpoints/` (`--probes DIR`): maps, scans and validation rows
    /// that share it run a probe of the same scene and end time once.
    pub probes: Option<PathBuf>,
}

/// What [`run_map`] did.
#[derive(Clone, Debug, Default)]
pub struct MapReport {
    /// Results of this shard's pairs (read back or run), in pair order.
    pub results: Vec<CriticalResult>,
    /// Pairs read back from the results file.
    pub skipped: usize,
    /// True if interrupted before every pair of the shard finished.
    pub interrupted: bool,
}

impl CriticalMap {
    /// Where the probes keep checkpoints and results: `--probes`, else
    /// `OUT.checkpoints/` beside the results file, else nowhere.
    pub fn probe_dir(&self) -> Option<PathBuf> {
        self.probes
            .clone()
            .or_else(|| self.out.as_deref().map(checkpoint_dir))
    }

    /// The options of every pair, in order (κ outer, μ inner).
    pub fn pairs(&self) -> Vec<CriticalOptions> {
        let mut out = Vec::new();
        for &kappa in &self.kappas {
            for &viscosity in &self.viscosities {
                out.push(CriticalOptions {
                    kappa,
                    viscosity,
                    ..self.base.clone()
                });
            }
        }
        out
    }
}

/// The key of a pair's settings: its probes' scene at `lo` and the bracket
/// (a resumed map reuses only results made with the same settings).
pub fn pair_key(o: &CriticalOptions) -> Result<String, StudyError> {
    let scene = probe_scene(o, o.lo)?.validate()?;
    Ok(format!(
        "{}-{:x}-{:x}-{:x}-{:x}",
        run_key(&scene, o.until),
        o.lo.to_bits(),
        o.hi.to_bits(),
        o.tol.to_bits(),
        o.departure.to_bits()
    ))
}

/// Runs the map's pairs of this shard; `log` is told each probe.
pub fn run_map(
    map: &CriticalMap,
    log: &mut dyn FnMut(&CriticalOptions, &Probe),
) -> Result<MapReport, StudyError> {
    let pairs = map.pairs();
    let mut keys = Vec::with_capacity(pairs.len());
    for o in &pairs {
        keys.push(pair_key(o)?);
    }
    let b = &map.base;
    let settings = CriticalSettings::of(
        b,
        &map.kappas,
        &map.viscosities,
        Twists::Bisection {
            lo: b.lo,
            hi: b.hi,
            tol: b.tol,
        },
    )?;
    let previous: Vec<PairRecord> = match &map.out {
        Some(p) => read_results(p)?,
        None => Vec::new(),
    };
    let (si, sn) = map.shard;
    let mut report = MapReport::default();
    for (index, (o, key)) in pairs.iter().zip(&keys).enumerate() {
        if index % sn != si {
            continue;
        }
        let id = pair_id(o);
        if let Some(r) = previous.iter().find(|r| r.id == id) {
            let out = map.out.as_deref().unwrap_or(Path::new(""));
            if r.key != *key {
                return Err(io(
                    out,
                    format!(
                        "holds a result for {id} made with other settings; use another --out, \
                         or delete the file to start over"
                    ),
                ));
            }
            report.results.push(r.result.clone());
            report.skipped += 1;
            continue;
        }
        let o = CriticalOptions {
            checkpoints: map.probe_dir(),
            ..o.clone()
        };
        let r = match critical_twist(&o, &mut |p| log(&o, p)) {
            Err(StudyError::Interrupted) => {
                report.interrupted = true;
                return Ok(report);
            }
            r => r?,
        };
        if let Some(out) = &map.out {
            let line = PairRecord {
                pair: index,
                id,
                key: key.clone(),
                result: r,
                settings: Some(settings.clone()),
            };
            append_result(out, &line)?;
            report.results.push(line.result);
        } else {
            report.results.push(r);
        }
        if o.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            report.interrupted = true;
            return Ok(report);
        }
    }
    Ok(report)
}

/// Joins the results files of a map's shards: every pair once (a pair
/// found twice with the same settings kept once, the same record whatever
/// the order of the files), ordered by κ, then μ. A record made with other
/// settings than the first (another scene, `--set`, end time, `--kappa`,
/// `--viscosity`, bracket, departure threshold or version) is refused
/// naming the setting, and so are a line that is not a pair's record and
/// files with none ([`read_shards`]).
pub fn merge_map(inputs: &[PathBuf]) -> Result<Vec<PairRecord>, StudyError> {
    Ok(by_pair(read_shards(inputs)?))
}

/// Joins the results files of several maps made with other settings on
/// purpose (the grid and the creeping-flow engine, other caps): nothing is
/// compared, and every pair is kept once for each settings it was made
/// with ([`read_studies`]), ordered by κ, then μ, then the files' order.
pub fn merge_map_studies(inputs: &[PathBuf]) -> Result<Vec<PairRecord>, StudyError> {
    Ok(by_pair(read_studies(inputs)?))
}

/// κ, then μ; the order read for the same pair.
fn by_pair(mut all: Vec<PairRecord>) -> Vec<PairRecord> {
    all.sort_by(|a, b| {
        let (a, b) = (&a.result.options, &b.result.options);
        a.kappa
            .total_cmp(&b.kappa)
            .then(a.viscosity.total_cmp(&b.viscosity))
    });
    all
}
