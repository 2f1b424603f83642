//! The README's "What reproduces" list against the stored validation
//! results it cites: each line's verdict is its row's verdict in the
//! linked results, and every figure in its closing parenthesis is a figure
//! of the linked files (at the README's rounding), so that the two cannot
//! drift apart.

use std::collections::BTreeMap;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// One claim line of the README: `- **R1** text: **verdict** (figures; [file](path) ...)`.
#[derive(Debug)]
struct Claim {
    row: String,
    verdict: String,
    figures: String,
    links: Vec<PathBuf>,
}

/// The `(label, target)` of every Markdown link in `text`.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("](") {
        let after = &rest[i + 2..];
        match after.find(')') {
            Some(j) => {
                out.push(after[..j].to_string());
                rest = &after[j..];
            }
            None => break,
        }
    }
    out
}

/// The verdicts a claim line can state, each with the words that open
/// its parenthesis.
const VERDICTS: [(&str, &str); 3] = [
    ("reproduced", ": **reproduced** ("),
    ("not reproduced", ": not reproduced ("),
    ("partial", ": partial ("),
];

/// The claim lines of the README's "What reproduces" section.
fn claims(readme: &str) -> Vec<Claim> {
    let section = format!("\n{readme}");
    let section = section
        .split("\n## What reproduces")
        .nth(1)
        .expect("a What reproduces section")
        .split("\n## ")
        .next()
        .unwrap_or_default();
    let mut out = Vec::new();
    for line in section.lines().filter(|l| l.starts_with("- **")) {
        let row = line[4..].split("**").next().unwrap_or_default().to_string();
        // The verdict is the first of the three phrases after the claim.
        let Some((at, verdict, phrase)) = VERDICTS
            .iter()
            .filter_map(|(v, p)| line.find(p).map(|i| (i, *v, *p)))
            .min_by_key(|(i, _, _)| *i)
        else {
            out.push(Claim {
                row,
                verdict: String::new(),
                figures: String::new(),
                links: Vec::new(),
            });
            continue;
        };
        let figures = line[at + phrase.len()..]
            .trim_end()
            .trim_end_matches('.')
            .strip_suffix(')')
            .unwrap_or_default()
            .to_string();
        let verdict = verdict.to_string();
        let links = links(&figures)
            .into_iter()
            .filter(|t| t.starts_with("assets/"))
            .map(|t| root().join(t))
            .collect();
        out.push(Claim {
            row,
            verdict,
            figures,
            links,
        });
    }
    out
}

/// The rows of a merged validation table (`ibrod validate --full` text):
/// `row -> (verdict, the row's lines)`.
fn table_rows(text: &str) -> BTreeMap<String, (String, String)> {
    let mut rows = BTreeMap::new();
    let lines: Vec<&str> = text.lines().collect();
    // The settings above the table hold figures the rows share.
    let header: String = lines
        .iter()
        .take_while(|l| !l.starts_with("row "))
        .map(|l| format!("{l}\n"))
        .collect();
    for (k, line) in lines.iter().enumerate() {
        let mut words = line.split_whitespace();
        let Some(row) = words.next() else { continue };
        let is_row = (row.starts_with('R') || row.starts_with('C'))
            && row.len() > 1
            && row[1..].chars().all(|c| c.is_ascii_digit());
        if !is_row {
            continue;
        }
        let rest: Vec<&str> = words.collect();
        let verdict = if rest.first() == Some(&"not") {
            format!("not {}", rest.get(1).copied().unwrap_or_default())
        } else {
            rest.first().copied().unwrap_or_default().to_string()
        };
        if !["reproduced", "not reproduced", "partial"].contains(&verdict.as_str()) {
            continue;
        }
        let body = format!(
            "{header}{line}\n{}",
            lines.get(k + 1).copied().unwrap_or_default()
        );
        rows.insert(row.to_string(), (verdict, body));
    }
    rows
}

/// Every number in `text` (thousands written `21 900` read as one), with
/// its count of decimals (the exponent's digits are not decimals: `6.0e-7`
/// has one).
fn numbers(text: &str) -> Vec<(f64, i32)> {
    let joined = {
        let b: Vec<char> = text.chars().collect();
        let mut s = String::new();
        for (i, c) in b.iter().enumerate() {
            let thin = *c == ' ' || *c == '\u{202f}' || *c == '\u{2009}';
            let digits_after = b
                .get(i + 1..i + 4)
                .is_some_and(|d| d.iter().all(|c| c.is_ascii_digit()))
                && !b
                    .get(i + 4)
                    .is_some_and(|c| c.is_ascii_digit() || *c == '.');
            if thin && i > 0 && b[i - 1].is_ascii_digit() && digits_after {
                continue;
            }
            s.push(*c);
        }
        s
    };
    let t: Vec<char> = joined.replace('−', "-").chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        // A reference (eq. 23, Fig. 5, §7) is not a figure.
        let before: String = t[i.saturating_sub(5)..i].iter().collect();
        let reference = ["eq. ", "Fig. ", "Figs. ", "§"]
            .iter()
            .any(|r| before.ends_with(r));
        let starts = t[i].is_ascii_digit()
            && !reference
            && (i == 0
                || !(t[i - 1].is_ascii_alphanumeric() || t[i - 1] == '_' || t[i - 1] == '.'));
        if !starts {
            i += 1;
            continue;
        }
        let mut j = i;
        while j < t.len() && t[j].is_ascii_digit() {
            j += 1;
        }
        let mut decimals = 0;
        if j + 1 < t.len() && t[j] == '.' && t[j + 1].is_ascii_digit() {
            j += 1;
            while j < t.len() && t[j].is_ascii_digit() {
                j += 1;
                decimals += 1;
            }
        }
        let mut exp = String::new();
        if j + 1 < t.len()
            && (t[j] == 'e' || t[j] == 'E')
            && (t[j + 1].is_ascii_digit() || t[j + 1] == '-')
        {
            let mut k = j + 1;
            if t[k] == '-' {
                k += 1;
            }
            while k < t.len() && t[k].is_ascii_digit() {
                k += 1;
            }
            exp = t[j..k].iter().collect();
            j = k;
        }
        let mantissa: String = t[i..j - exp.len()].iter().collect();
        let sign = if i > 0 && t[i - 1] == '-' { -1.0 } else { 1.0 };
        if let Ok(v) = format!("{mantissa}{exp}").parse::<f64>() {
            // Decimals of the value, not of the mantissa, for the rounding.
            let e: i32 = exp.trim_start_matches(['e', 'E']).parse().unwrap_or(0);
            out.push((sign * v, decimals - e));
        }
        i = j;
    }
    out
}

/// True when `figure` (written with `decimals` decimals) is `source` at
/// that rounding, sign aside (the README writes "a fall of 3 %" for −3 %).
fn rounds_to(source: f64, figure: f64, decimals: i32) -> bool {
    let scale = 10f64.powi(decimals);
    let r = (source.abs() * scale).round() / scale;
    (r - figure.abs()).abs() <= 0.5e-9 * figure.abs().max(1e-300) + 1e-300
}

/// The claims of the README, each with the text of the results it cites.
fn checked_claims() -> Vec<(Claim, String, Option<String>)> {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README");
    let list = claims(&readme);
    assert!(
        list.len() >= 13,
        "the list names every claim: {}",
        list.len()
    );
    list.into_iter()
        .map(|c| {
            let mut sources = String::new();
            let mut verdict = None;
            for p in &c.links {
                let text = std::fs::read_to_string(p)
                    .unwrap_or_else(|e| panic!("{}: {} links {}: {e}", c.row, c.row, p.display()));
                if p.extension().is_some_and(|e| e == "txt") {
                    if let Some((v, body)) = table_rows(&text).get(&c.row) {
                        verdict = Some(v.clone());
                        sources += body;
                        continue;
                    }
                }
                sources += &text;
            }
            (c, sources, verdict)
        })
        .collect()
}

#[test]
fn every_readme_claim_cites_its_stored_results_and_repeats_them() {
    for (c, sources, verdict) in checked_claims() {
        assert!(
            !c.links.is_empty(),
            "{}: the line links no stored results under assets/",
            c.row
        );
        let verdict =
            verdict.unwrap_or_else(|| panic!("{}: no linked validation table has the row", c.row));
        assert_eq!(
            c.verdict, verdict,
            "{}: README says {:?}, the results {:?}",
            c.row, c.verdict, verdict
        );
        let have = numbers(&sources);
        // The figures without the link targets (file names hold numbers).
        let mut text = c.figures.clone();
        for l in links(&c.figures) {
            text = text.replace(&format!("]({l})"), "]");
        }
        for (figure, decimals) in numbers(&text) {
            let found = have
                .iter()
                .any(|(v, _)| rounds_to(*v, figure, decimals.max(0)));
            assert!(
                found,
                "{}: the figure {figure} of {:?} is in none of its results",
                c.row, c.figures
            );
        }
    }
}

#[test]
fn the_check_catches_a_moved_figure_and_a_wrong_verdict() {
    let rows = table_rows(
        "row  verdict  time s  paper | ibrod\nR1   reproduced   230  relaxes\n     ibrod: ratio 6.0e-7 at 60 s\nR2   not reproduced  10  ring\n     ibrod: r = 0.998\n",
    );
    assert_eq!(rows["R1"].0, "reproduced");
    assert_eq!(rows["R2"].0, "not reproduced");
    let have = numbers(&rows["R1"].1);
    let has = |x: &str| {
        numbers(x)
            .iter()
            .all(|(f, d)| have.iter().any(|(v, _)| rounds_to(*v, *f, (*d).max(0))))
    };
    assert!(has("6.0e-7 at 60 s"));
    assert!(!has("6.1e-7 at 60 s"), "a moved figure is caught");
    assert!(!has("6.0e-7 at 61 s"));
    assert_eq!(
        numbers("21 900 s and 314 001 s, 3.5e-3"),
        vec![(21900.0, 0), (314001.0, 0), (3.5e-3, 4)]
    );
    let readme = "## What reproduces\n\n- **R1** relaxes: **reproduced** (E = 6.0e-7; [table](assets/x.txt)).\n- **R2** rings: not reproduced (r = 0.998; [t](assets/x.txt)).\n";
    let c = claims(readme);
    assert_eq!(
        (c[0].row.as_str(), c[0].verdict.as_str()),
        ("R1", "reproduced")
    );
    assert_eq!(c[1].verdict, "not reproduced");
    assert!(c[0].figures.starts_with("E = 6.0e-7"), "{}", c[0].figures);
    assert_eq!(c[0].links, vec![root().join("assets/x.txt")]);
}
