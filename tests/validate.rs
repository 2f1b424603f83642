//! The quick validation (`ibrod validate --quick`) as a regression test: every
//! quick row must run and report, and the rows that reproduced when this
//! baseline was set must still reproduce. Run with
//! `cargo test --release --test validate -- --nocapture` (a few minutes).

use ibrod::study::validate::{rows_of, validate, Mode, Verdict};

/// Rows of the quick mode that reproduced when the baseline was recorded,
/// with the verdict each must keep (or better).
const BASELINE: &[(&str, Verdict)] = &[
    // Set 2026-12-13 at the quick settings: τc(κ = 1.5) bracketed in
    // [2.28π, 2.44π], below the paper's [2.5π, 3.0π]. Every other quick row
    // was `not reproduced` then (see the report printed by the test).
    ("R6", Verdict::Partial),
    // Set 2026-12-15 (issue 14): the closed-ring rows at 32³, 100 points.
    ("C1", Verdict::Reproduced),
    ("C2", Verdict::Reproduced),
    ("C3", Verdict::Reproduced),
];

fn rank(v: Verdict) -> u8 {
    match v {
        Verdict::NotReproduced => 0,
        Verdict::Partial => 1,
        Verdict::Reproduced => 2,
    }
}

#[test]
fn quick_validation_does_not_regress() {
    let report = validate(Mode::Quick, &[], &[], &mut |r| {
        eprintln!("{} {} in {:.0} s", r.row, r.verdict.name(), r.seconds)
    })
    .expect("quick validation runs");
    println!("{}", report.text());
    let rows: Vec<&str> = report.rows.iter().map(|r| r.row.as_str()).collect();
    assert_eq!(rows, rows_of(Mode::Quick), "every quick row reports");
    for r in &report.rows {
        assert!(!r.ibrod.is_empty(), "{} reports a value", r.row);
        assert!(!r.commands.is_empty(), "{} names its command", r.row);
    }
    let mut regressions = Vec::new();
    for (row, want) in BASELINE {
        let got = report
            .rows
            .iter()
            .find(|r| r.row == *row)
            .map(|r| r.verdict)
            .expect("baseline row is a quick row");
        if rank(got) < rank(*want) {
            regressions.push(format!("{row}: was {}, now {}", want.name(), got.name()));
        }
    }
    assert!(
        regressions.is_empty(),
        "quick rows regressed: {}",
        regressions.join("; ")
    );
}
