//! A scan (paper Fig. 5): every pair of a map probed at a list of
//! twists, with both readings, spread over shards; its results file and
//! merge.

use super::{
    io, probe, probe_scene, CriticalMap, CriticalOptions, CriticalSettings, Probe, Twists,
};
use crate::error::StudyError;
use crate::run::run_key;
use crate::study::results::{read_results, read_shards, read_studies, ResultLine};
use crate::study::sweep::clean_number;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A scan of the map's pairs over a list of twists (paper Fig. 5): one probe
/// at every τ of every pair, with both readings, instead of a bisection.
#[derive(Clone, Debug)]
pub struct ScanPoint {
    /// The pair's curvature κ, 1/cm.
    pub kappa: f64,
    /// The pair's viscosity μ, g/(cm s).
    pub viscosity: f64,
    /// The probe (its τ/π inside).
    pub probe: Probe,
}

/// One line of a scan's results file.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScanRecord {
    /// The point's index in the scan (pairs outer, τ inner).
    pub scan: usize,
    /// `kappa=…,viscosity=…,tau=…pi`.
    pub id: String,
    /// The settings the probe ran with ([`run_key`] and the departure).
    pub key: String,
    /// The pair's curvature κ, 1/cm.
    pub kappa: f64,
    /// The pair's viscosity μ, g/(cm s).
    pub viscosity: f64,
    /// The probe.
    pub probe: Probe,
    /// The scan's settings (absent in lines of older ibrods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings: Option<CriticalSettings>,
}

impl ResultLine for ScanRecord {
    const WHAT: &'static str = "critical-twist scan point";
    fn id(&self) -> &str {
        &self.id
    }
    fn merge_id(&self) -> String {
        format!("{} {}", self.id, self.key)
    }
    fn settings(&self) -> Vec<(String, String)> {
        CriticalSettings::of_record(self.settings.as_ref())
    }
}

impl ScanPoint {
    fn record(&self, index: usize, key: &str, settings: &CriticalSettings) -> ScanRecord {
        ScanRecord {
            scan: index,
            id: scan_id(self.kappa, self.viscosity, self.probe.tau_over_pi),
            key: key.to_string(),
            kappa: self.kappa,
            viscosity: self.viscosity,
            probe: self.probe.clone(),
            settings: Some(settings.clone()),
        }
    }
}

fn scan_id(kappa: f64, viscosity: f64, tau_over_pi: f64) -> String {
    format!(
        "kappa={kappa},viscosity={viscosity},tau={}pi",
        clean_number(tau_over_pi)
    )
}

/// What [`run_scan`] did.
#[derive(Clone, Debug, Default)]
pub struct ScanReport {
    /// This shard's points (read back or run), in order.
    pub points: Vec<ScanPoint>,
    /// Points read back from the results file.
    pub skipped: usize,
    /// True if interrupted before every point of the shard finished.
    pub interrupted: bool,
}

/// Probes every pair of `map` at every τ/π of `taus` (pairs outer, τ
/// inner), the shard `map.shard` taking the points with `index % N == I`;
/// points already in the results file with the same settings are read
/// back, finished ones appended.
pub fn run_scan(
    map: &CriticalMap,
    taus: &[f64],
    log: &mut dyn FnMut(&ScanPoint),
) -> Result<ScanReport, StudyError> {
    let previous = match &map.out {
        Some(p) => read_results(p)?,
        None => Vec::new(),
    };
    let settings = CriticalSettings::of(
        &map.base,
        &map.kappas,
        &map.viscosities,
        Twists::Scan(taus.to_vec()),
    )?;
    let (si, sn) = map.shard;
    let mut report = ScanReport::default();
    let mut index = 0;
    for pair in map.pairs() {
        for &t in taus {
            let this = index;
            index += 1;
            if this % sn != si {
                continue;
            }
            let scene = probe_scene(&pair, t)?.validate()?;
            let key = format!(
                "{}-{:x}",
                run_key(&scene, pair.until),
                pair.departure.to_bits()
            );
            let id = scan_id(pair.kappa, pair.viscosity, t);
            if let Some(r) = previous.iter().find(|r: &&ScanRecord| r.id == id) {
                if r.key != key {
                    let out = map.out.as_deref().unwrap_or(Path::new(""));
                    return Err(io(
                        out,
                        format!(
                            "holds a result for {id} made with other settings; use another --out, \
                             or delete the file to start over"
                        ),
                    ));
                }
                report.points.push(ScanPoint {
                    kappa: r.kappa,
                    viscosity: r.viscosity,
                    probe: r.probe.clone(),
                });
                report.skipped += 1;
                continue;
            }
            let o = CriticalOptions {
                checkpoints: map.probe_dir(),
                ..pair.clone()
            };
            let p = match probe(&o, t) {
                Err(StudyError::Interrupted) => {
                    report.interrupted = true;
                    return Ok(report);
                }
                r => r?,
            };
            let point = ScanPoint {
                kappa: pair.kappa,
                viscosity: pair.viscosity,
                probe: p,
            };
            log(&point);
            if let Some(out) = &map.out {
                crate::study::results::append_result(out, &point.record(this, &key, &settings))?;
            }
            report.points.push(point);
        }
    }
    Ok(report)
}

/// Joins the results files of a scan's shards: every point once, in
/// order (a point found twice with the same settings kept once); a point
/// made with other settings than the first is refused naming the setting
/// ([`read_shards`]). The records written out are a scan's results file of
/// their own. Files whose first line is not a scan point (a bisection's
/// results) give no points, for [`super::merge_map`] to read.
pub fn merge_scan(inputs: &[PathBuf]) -> Result<Vec<ScanRecord>, StudyError> {
    merge_scan_with(inputs, read_shards)
}

/// [`merge_scan`] of several scans made with other settings on purpose:
/// nothing compared, every point kept once for each settings
/// ([`read_studies`]).
pub fn merge_scan_studies(inputs: &[PathBuf]) -> Result<Vec<ScanRecord>, StudyError> {
    merge_scan_with(inputs, read_studies)
}

fn merge_scan_with(
    inputs: &[PathBuf],
    read: fn(&[PathBuf]) -> Result<Vec<ScanRecord>, StudyError>,
) -> Result<Vec<ScanRecord>, StudyError> {
    let first_line_is_scan = |p: &PathBuf| {
        std::fs::read_to_string(p)
            .ok()
            .and_then(|t| {
                let line = t.lines().next()?.to_string();
                serde_json::from_str::<serde_json::Value>(&line).ok()
            })
            .is_some_and(|v| v.get("scan").is_some())
    };
    if !inputs.first().is_some_and(first_line_is_scan) {
        return Ok(Vec::new());
    }
    let mut all = read(inputs)?;
    all.sort_by_key(|r| r.scan);
    Ok(all)
}

impl ScanRecord {
    /// The point of the scan this line records.
    pub fn point(&self) -> ScanPoint {
        ScanPoint {
            kappa: self.kappa,
            viscosity: self.viscosity,
            probe: self.probe.clone(),
        }
    }
}
