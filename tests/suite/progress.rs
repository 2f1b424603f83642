//! Progress lines in a log: a run whose standard error is not a terminal
//! prints a line on the simulation's progress schedule (`--progress-every`
//! seconds of wall time), with the simulated time, the steps, the rate, the
//! settle rule's forecast where it has one and the time left; `--quiet`
//! silences it. (The tests' standard error is a pipe, not a terminal.)

use crate::common;

/// The progress lines of `ibrod run` with `args` (after the small loop
/// scene's), and its standard error.
fn progress(dir: &std::path::Path, scene: &str, args: &[&str]) -> (Vec<String>, String) {
    let mut all = vec!["run", scene];
    all.extend_from_slice(&common::SMALL);
    all.extend_from_slice(args);
    let out = common::ibrod_ok(dir, &all);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    let lines = err
        .lines()
        .filter(|l| l.starts_with("progress: "))
        .map(String::from)
        .collect();
    (lines, err)
}

/// The number after `key` in `line` (up to the next space or comma).
fn number_after(line: &str, key: &str) -> f64 {
    let at = line.find(key).unwrap_or_else(|| panic!("{key} in {line}")) + key.len();
    line[at..]
        .split([' ', ','])
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("a number after {key} in {line}"))
}

#[test]
fn a_run_in_a_log_prints_a_line_on_its_wall_time_schedule() {
    let dir = common::tempdir();
    let d = dir.path();
    // A microsecond between lines: every step is due.
    let (lines, _) = progress(
        d,
        "loop",
        &[
            "--steps",
            "6",
            "--progress-every",
            "1e-6",
            "--out",
            "a.mcap",
        ],
    );
    assert_eq!(lines.len(), 6, "{lines:?}");
    for (k, l) in lines.iter().enumerate() {
        let step = k + 1;
        assert!(l.contains(&format!("step {step} of 6")), "{l}");
        let t = number_after(l, "t = ");
        assert!((t - 0.02 * step as f64).abs() < 1e-9, "{l}");
        assert!(number_after(l, "s of ") == 6.0, "{l}");
        assert!(l.contains(" steps/s ("), "{l}");
        assert!(
            l.contains(" s simulated per s)") && l.contains(", ETA "),
            "{l}"
        );
        assert!(!l.contains("settle forecast"), "no settle rule: {l}");
    }
    // An hour between lines: only the run's last step reports.
    let (lines, _) = progress(
        d,
        "loop",
        &[
            "--steps",
            "6",
            "--progress-every",
            "3600",
            "--out",
            "b.mcap",
        ],
    );
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(
        lines[0].contains("step 6 of 6") && lines[0].ends_with("ETA 0 s"),
        "{lines:?}"
    );
    // --quiet: nothing on standard error.
    let (lines, err) = progress(
        d,
        "loop",
        &[
            "--steps",
            "6",
            "--progress-every",
            "1e-6",
            "--quiet",
            "--out",
            "c.mcap",
        ],
    );
    assert!(lines.is_empty() && err.is_empty(), "{err}");
    // A period that is not a positive number of seconds.
    for bad in ["0", "-1", "inf"] {
        let out = common::ibrod(d, &["run", "loop", "--steps", "1", "--progress-every", bad]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(&format!("--progress-every {bad}")), "{err}");
    }
}

#[test]
fn a_run_to_rest_names_the_settle_rules_forecast() {
    let dir = common::tempdir();
    // A straight rod of one turn of twist in creeping flow at μ = 100: the
    // settle rule samples every 500 s (its automatic window, 5 μ·s), so it
    // forecasts from the second boundary, 1000 s, on; the cap, 3000 s,
    // comes first.
    let (lines, _) = progress(
        dir.path(),
        "stokes-plectoneme",
        &[
            "--set",
            "rod.twist=1pi",
            "--set",
            "time.end=3000",
            "--progress-every",
            "1e-6",
            "--summary-json",
            "s.json",
            "--out",
            "r.mcap",
        ],
    );
    let first = lines
        .iter()
        .position(|l| l.contains("(settle forecast)"))
        .unwrap_or_else(|| panic!("no forecast: {lines:?}"));
    assert!(
        number_after(&lines[first], "t = ") >= 1000.0,
        "{}",
        lines[first]
    );
    assert!(number_after(&lines[first - 1], "t = ") < 1000.0);
    assert!(lines[first..]
        .iter()
        .all(|l| l.contains("at rest by about ")));
    // The last line's forecast is the rule's at the end of the run, as the
    // summary reports it.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("s.json")).unwrap()).unwrap();
    let projected = summary["settle"]["projected_rest"]
        .as_f64()
        .expect("a forecast in the summary");
    let last = number_after(lines.last().unwrap(), "at rest by about ");
    assert!(
        (last - projected).abs() <= 5e-3 * projected,
        "{last} against {projected}"
    );
}
