//! The documentation stays true to the code: `docs/scenes.md` is the scene
//! schema's own text, every `ibrod …` command that README.md and `docs/`
//! quote is accepted by the command line, every link resolves inside the
//! repository, every figure and study under `assets/` is used, and no text
//! speaks of how the project was made.

use crate::common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and every Markdown page under `docs/`, as (repository-relative
/// path, text).
fn pages() -> Vec<(String, String)> {
    let mut out = vec![("README.md".to_string(), read(&root().join("README.md")))];
    let mut docs: Vec<PathBuf> = files_under(&root().join("docs"))
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    for p in docs {
        out.push((relative(&p), read(&p)));
    }
    out
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("read {}: {e}", p.display()))
}

fn relative(p: &Path) -> String {
    p.strip_prefix(root())
        .unwrap_or(p)
        .to_string_lossy()
        .replace('\\', "/")
}

/// Every file under `dir`, recursively (none if it does not exist).
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

// ---------------------------------------------------------------- scenes.md

#[test]
fn docs_scenes_md_is_the_scene_schema() {
    let path = root().join("docs/scenes.md");
    let file = read(&path);
    let generated = ibrod::scene::reference_markdown();
    if file != generated {
        let line = file
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(file.lines().count().min(generated.lines().count()));
        panic!(
            "docs/scenes.md differs from the scene schema from line {}:\n  file:   {:?}\n  schema: {:?}\nregenerate it: cargo run --release -- scenes --reference --markdown > docs/scenes.md",
            line + 1,
            file.lines().nth(line).unwrap_or("(end of file)"),
            generated.lines().nth(line).unwrap_or("(end of text)"),
        );
    }
}

#[test]
fn the_markdown_reference_names_every_key_and_preset() {
    let text = ibrod::scene::reference_markdown();
    for s in ibrod::scene::SCHEMA {
        assert!(text.contains(&format!("| `{}` |", s.key)), "{}", s.key);
    }
    for (name, _) in ibrod::scene::PRESETS {
        assert!(text.contains(&format!("| `{name}` |")), "{name}");
    }
}

#[test]
fn every_toml_block_in_the_docs_is_a_valid_scene() {
    let mut n = 0;
    for (page, text) in pages() {
        for block in fenced_blocks(&text) {
            if block.info != "toml" {
                continue;
            }
            n += 1;
            let scene = ibrod::scene::Scene::from_toml(&block.body, &page)
                .unwrap_or_else(|e| panic!("{page}:{}: {e}", block.line));
            scene
                .validate()
                .unwrap_or_else(|e| panic!("{page}:{}: {e}", block.line));
        }
    }
    assert!(n > 0, "no toml block found");
}

// ------------------------------------------------------------ fenced blocks

struct Block {
    /// The info string (`sh`, `toml`, …; empty for none).
    info: String,
    /// Line number of the first line of the body (1-based).
    line: usize,
    body: String,
}

/// The fenced code blocks of a Markdown text.
fn fenced_blocks(text: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut open: Option<Block> = None;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        if let Some(rest) = t.strip_prefix("```") {
            match open.take() {
                Some(b) => out.push(b),
                None => {
                    open = Some(Block {
                        info: rest.trim().to_string(),
                        line: i + 2,
                        body: String::new(),
                    })
                }
            }
            continue;
        }
        if let Some(b) = open.as_mut() {
            b.body.push_str(line);
            b.body.push('\n');
        }
    }
    out
}

/// The text outside fenced blocks, fenced lines blanked (so line numbers
/// stay).
fn prose(text: &str) -> String {
    let mut inside = false;
    let mut out = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            inside = !inside;
            out.push('\n');
            continue;
        }
        if !inside {
            out.push_str(line);
        }
        out.push('\n');
    }
    out
}

// ----------------------------------------------------------------- commands

/// One command line a page quotes.
#[derive(Debug)]
struct Quoted {
    page: String,
    line: usize,
    /// The arguments after `ibrod`.
    args: Vec<String>,
    /// A synopsis (`[--step N | --time T]`) or a command named in a
    /// sentence: only the subcommand and the flag names are checked.
    synopsis: bool,
}

/// Splits a shell line into words: quotes, backslash escapes, a `#` comment
/// at the start of a word; operators (`|`, `&&`, `;`, redirections) become
/// words of their own, marked by a leading NUL.
fn shell_words(line: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut cur = String::new();
    let mut has = false;
    let mut chars = line.chars().peekable();
    let push = |cur: &mut String, has: &mut bool, words: &mut Vec<String>| {
        if *has {
            words.push(std::mem::take(cur));
            *has = false;
        }
    };
    while let Some(c) = chars.next() {
        match c {
            '\'' => {
                has = true;
                for d in chars.by_ref() {
                    if d == '\'' {
                        break;
                    }
                    cur.push(d);
                }
            }
            '"' => {
                has = true;
                while let Some(d) = chars.next() {
                    match d {
                        '"' => break,
                        '\\' => {
                            if let Some(&e) = chars.peek() {
                                if matches!(e, '"' | '\\' | '$' | '`') {
                                    cur.push(e);
                                    chars.next();
                                    continue;
                                }
                            }
                            cur.push('\\');
                        }
                        _ => cur.push(d),
                    }
                }
            }
            '\\' => {
                has = true;
                if let Some(d) = chars.next() {
                    cur.push(d);
                }
            }
            '#' if !has => break,
            c if c.is_whitespace() => push(&mut cur, &mut has, &mut words),
            '|' | ';' | '&' | '>' | '<' => {
                // 2> and 2>&1: the digit belongs to the operator.
                if has && (c == '>' || c == '<') && (cur == "1" || cur == "2") {
                    cur.clear();
                    has = false;
                }
                push(&mut cur, &mut has, &mut words);
                let mut op = String::from('\0');
                op.push(c);
                while let Some(&d) = chars.peek() {
                    if matches!(d, '|' | '&' | '>' | '<') {
                        op.push(d);
                        chars.next();
                    } else {
                        break;
                    }
                }
                words.push(op);
            }
            _ => {
                has = true;
                cur.push(c);
            }
        }
    }
    push(&mut cur, &mut has, &mut words);
    words
}

/// Expands `$NAME` and `${NAME}` from `vars`; `None` if a variable is not
/// known (the command cannot be checked as written).
fn expand(line: &str, vars: &BTreeMap<String, String>) -> Option<String> {
    let mut out = String::new();
    let mut rest = line;
    let mut in_single = false;
    while let Some(c) = rest.chars().next() {
        if c == '\'' {
            in_single = !in_single;
        }
        if c == '$' && !in_single {
            let after = &rest[1..];
            let (name, used) = if let Some(inner) = after.strip_prefix('{') {
                let end = inner.find('}')?;
                (&inner[..end], end + 2)
            } else {
                let end = after
                    .find(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '_'))
                    .unwrap_or(after.len());
                (&after[..end], end)
            };
            if name.is_empty() {
                out.push('$');
                rest = after;
                continue;
            }
            out.push_str(vars.get(name)?);
            rest = &after[used..];
            continue;
        }
        out.push(c);
        rest = &rest[c.len_utf8()..];
    }
    Some(out)
}

/// A simple assignment `NAME="value"` (or `NAME=value`) on a line of its own.
fn assignment(line: &str) -> Option<(String, String)> {
    let (name, value) = line.trim().split_once('=')?;
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return None;
    }
    let words = shell_words(value);
    (words.len() <= 1).then(|| (name.to_string(), words.concat()))
}

/// The arguments after `ibrod` in each command of a list of shell words
/// (`cargo run --release -- ARGS` counts as `ibrod ARGS`).
fn ibrod_commands(words: &[String]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for segment in words.split(|w| w.starts_with("\0|") || w == "\0;" || w.starts_with("\0&")) {
        // Redirections end the arguments.
        let end = segment
            .iter()
            .position(|w| w.starts_with("\0>") || w.starts_with("\0<"))
            .unwrap_or(segment.len());
        let segment = &segment[..end];
        if let Some(i) = segment
            .iter()
            .position(|w| w == "ibrod" || w.ends_with("/ibrod"))
        {
            out.push(segment[i + 1..].to_vec());
        } else if let Some(i) = segment
            .windows(2)
            .position(|w| w[0] == "cargo" && w[1] == "run")
        {
            let rest = &segment[i + 2..];
            let args = match rest.iter().position(|w| w == "--") {
                Some(j) => rest[j + 1..].to_vec(),
                None => Vec::new(),
            };
            out.push(args);
        }
    }
    out
}

/// Every command a page quotes: in shell blocks (`sh`, `bash`) every line,
/// in `text`, `console` and unlabelled blocks the lines after a `$ `
/// prompt; continuation lines joined, simple `NAME="…"` assignments of the
/// block expanded; and inline code that starts with `ibrod `.
fn quoted_commands(page: &str, text: &str) -> (Vec<Quoted>, Vec<String>) {
    let mut out = Vec::new();
    let mut unknown = Vec::new();
    for block in fenced_blocks(text) {
        let shell = matches!(block.info.as_str(), "sh" | "bash" | "shell");
        let prompted = matches!(block.info.as_str(), "" | "text" | "console");
        if !shell && !prompted {
            continue;
        }
        let mut vars = BTreeMap::new();
        let mut pending = String::new();
        let mut start = block.line;
        for (i, raw) in block.body.lines().enumerate() {
            if pending.is_empty() {
                start = block.line + i;
            }
            let mut line = raw.to_string();
            if prompted && pending.is_empty() {
                match line.trim_start().strip_prefix("$ ") {
                    Some(rest) => line = rest.to_string(),
                    None => continue,
                }
            } else if shell && pending.is_empty() {
                if let Some(rest) = line.trim_start().strip_prefix("$ ") {
                    line = rest.to_string();
                }
            }
            if let Some(head) = line.trim_end().strip_suffix('\\') {
                pending.push_str(head);
                pending.push(' ');
                continue;
            }
            pending.push_str(&line);
            let full = std::mem::take(&mut pending);
            if let Some((name, value)) = assignment(&full) {
                vars.insert(name, value);
                continue;
            }
            let Some(expanded) = expand(&full, &vars) else {
                if full.contains("ibrod") {
                    unknown.push(format!("{page}:{start}: {full}"));
                }
                continue;
            };
            for args in ibrod_commands(&shell_words(&expanded)) {
                out.push(Quoted {
                    page: page.to_string(),
                    line: start,
                    args,
                    synopsis: false,
                });
            }
        }
    }
    for (line, span) in inline_code(&prose(text)) {
        let span = span.replace("\\|", "|");
        let Some(rest) = span.strip_prefix("ibrod ") else {
            continue;
        };
        if rest.contains('$') {
            unknown.push(format!("{page}:{line}: {span}"));
            continue;
        }
        // A synopsis (`[--step N | --time T]`), or a command named in a
        // sentence (`ibrod sweep merge` joins the shards).
        let synopsis = ["[", "...", "…", "|"].iter().any(|s| rest.contains(s))
            || rest
                .split_whitespace()
                .all(|w| w.chars().all(|c| c.is_ascii_lowercase() || c == '-'));
        let args = if synopsis {
            rest.split_whitespace().map(String::from).collect()
        } else {
            shell_words(rest)
                .into_iter()
                .take_while(|w| !w.starts_with('\0'))
                .collect()
        };
        out.push(Quoted {
            page: page.to_string(),
            line,
            args,
            synopsis,
        });
    }
    (out, unknown)
}

/// The inline code spans of a text with the line each starts on; a span
/// may wrap over lines (joined by a space).
fn inline_code(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut line = 1;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\n' {
            line += 1;
            continue;
        }
        if c != '`' {
            continue;
        }
        let mut ticks = 1;
        while chars.peek() == Some(&'`') {
            chars.next();
            ticks += 1;
        }
        let start = line;
        let mut span = String::new();
        let mut run = 0;
        let mut closed = false;
        for d in chars.by_ref() {
            if d == '`' {
                run += 1;
                if run == ticks {
                    closed = true;
                    break;
                }
                continue;
            }
            if run > 0 {
                span.extend(std::iter::repeat_n('`', run));
                run = 0;
            }
            if d == '\n' {
                line += 1;
                span.push(' ');
            } else {
                span.push(d);
            }
        }
        if closed {
            out.push((start, span.trim().to_string()));
        }
    }
    out
}

/// `ibrod ARGS` with the parse-only switch: clap's verdict, nothing run.
fn parse_only(dir: &Path, args: &[String]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(dir)
        .env("IBROD_PARSE_ONLY", "1")
        .args(args)
        .output()
        .expect("spawn ibrod")
}

/// The help text of `ibrod SUB… --help`, or `None` if that is no command.
fn help_of(dir: &Path, sub: &[String]) -> Option<String> {
    let mut args = sub.to_vec();
    args.push("--help".into());
    let out = parse_only(dir, &args);
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).into_owned())
}

/// A synopsis's flags, `--name` without brackets, values or punctuation.
fn synopsis_flags(args: &[String]) -> Vec<String> {
    args.iter()
        .flat_map(|a| a.split(['[', ']', '|', ',']))
        .filter_map(|w| {
            let w = w.trim_matches(|c: char| c == '.' || c == '…' || c == ')' || c == '(');
            let name = w.split('=').next().unwrap_or(w);
            (name.starts_with("--") && name.len() > 2).then(|| name.to_string())
        })
        .collect()
}

/// The leading words of a synopsis that name its (sub)command.
fn synopsis_command(args: &[String]) -> Vec<String> {
    args.iter()
        .take_while(|a| {
            a.chars().next().is_some_and(|c| c.is_ascii_lowercase())
                && a.chars().all(|c| c.is_ascii_lowercase() || c == '-')
        })
        .cloned()
        .collect()
}

fn check_command(dir: &Path, q: &Quoted) -> Result<(), String> {
    let at = format!("{}:{}: ibrod {}", q.page, q.line, q.args.join(" "));
    if q.synopsis {
        let sub = synopsis_command(&q.args);
        let help = help_of(dir, &sub)
            .ok_or_else(|| format!("{at}\n    `ibrod {} --help` fails", sub.join(" ")))?;
        let missing: Vec<String> = synopsis_flags(&q.args)
            .into_iter()
            .filter(|f| {
                !help.contains(&format!("{f} "))
                    && !help.contains(&format!("{f}\n"))
                    && !help.contains(&format!("{f}="))
            })
            .collect();
        if missing.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "{at}\n    not a flag of `ibrod {}`: {}",
                sub.join(" "),
                missing.join(", ")
            ))
        }
    } else {
        let out = parse_only(dir, &q.args);
        if out.status.success() {
            Ok(())
        } else {
            Err(format!(
                "{at}\n    {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ))
        }
    }
}

#[test]
fn every_command_the_docs_quote_is_accepted_by_the_command_line() {
    let dir = common::tempdir();
    let mut failures = Vec::new();
    let mut checked = 0;
    let mut synopses = 0;
    for (page, text) in pages() {
        let (quoted, unknown) = quoted_commands(&page, &text);
        failures.extend(
            unknown
                .into_iter()
                .map(|u| format!("{u}\n    uses a shell variable the page does not set")),
        );
        for q in &quoted {
            checked += 1;
            synopses += q.synopsis as usize;
            if let Err(e) = check_command(dir.path(), q) {
                failures.push(e);
            }
        }
    }
    eprintln!("{checked} quoted commands checked, {synopses} of them synopses or names");
    assert!(
        failures.is_empty(),
        "{} of {checked} quoted commands are refused:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(
        checked > 50 && synopses > 5,
        "{checked} commands, {synopses} synopses"
    );
}

#[test]
fn the_command_extraction_handles_shell_forms() {
    let text = "```sh\nQ=\"--set fluid.grid=32 --set 'rod.offset=[0.1, 0, 0]'\"\n\
ibrod sweep loop --vary rod.twist=1pi..2pi:1pi \\\n  $Q --out a.jsonl   # a comment\n\
timeout -s TERM 20 ibrod run loop > log.txt 2>&1 && ibrod inspect recordings/loop.rrd | head\n\
cargo run --release -- scenes --reference --markdown > docs/scenes.md\n```\n\
```text\n$ ibrod run loop --steps 3\nibrod: stopped early\n```\n\
Inline `ibrod render FILE --last -o out.png` and `ibrod inspect FILE [--step N \\| --time T]`.\n";
    let (q, unknown) = quoted_commands("t.md", text);
    assert!(unknown.is_empty(), "{unknown:?}");
    let args: Vec<String> = q.iter().map(|q| q.args.join(" ")).collect();
    assert_eq!(
        args,
        [
            "sweep loop --vary rod.twist=1pi..2pi:1pi --set fluid.grid=32 --set rod.offset=[0.1, 0, 0] --out a.jsonl",
            "run loop",
            "inspect recordings/loop.rrd",
            "scenes --reference --markdown",
            "run loop --steps 3",
            "render FILE --last -o out.png",
            "inspect FILE [--step N | --time T]",
        ]
    );
    assert_eq!(q[0].line, 3);
    assert!(q[6].synopsis && !q[5].synopsis);
    assert_eq!(synopsis_flags(&q[6].args), ["--step", "--time"]);
    assert_eq!(synopsis_command(&q[6].args), ["inspect"]);
    let (_, unknown) = quoted_commands("t.md", "```sh\nibrod run $SCENE\n```\n");
    assert_eq!(unknown.len(), 1);
}

#[test]
fn help_texts_show_no_escaped_quotes() {
    let dir = common::tempdir();
    let top = help_of(dir.path(), &[]).expect("ibrod --help");
    let subs: Vec<String> = top
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(String::from))
        .filter(|s| s != "help")
        .collect();
    assert!(subs.len() >= 10, "{subs:?}");
    let mut texts = vec![("ibrod --help".to_string(), top)];
    for s in &subs {
        let sub = [s.clone()];
        texts.push((
            format!("ibrod {s} --help"),
            help_of(dir.path(), &sub).expect("subcommand help"),
        ));
        for nested in ["merge"] {
            if let Some(h) = help_of(dir.path(), &[s.clone(), nested.to_string()]) {
                texts.push((format!("ibrod {s} {nested} --help"), h));
            }
        }
    }
    for (what, text) in texts {
        assert!(!text.contains("\\\""), "{what} shows \\\":\n{text}");
    }
}

// -------------------------------------------------------------------- links

/// GitHub's anchor of a heading: lowercase, punctuation dropped, spaces as
/// hyphens.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| {
            if c == ' ' {
                Some('-')
            } else if c.is_alphanumeric() || c == '-' || c == '_' {
                Some(c)
            } else {
                None
            }
        })
        .collect()
}

fn anchors(text: &str) -> BTreeSet<String> {
    prose(text)
        .lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| slug(l.trim_start_matches('#').replace('`', "").as_str()))
        .collect()
}

/// The targets of `[text](target)` and `![alt](target)` links in the prose.
fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in prose(text).lines().enumerate() {
        let mut rest = line;
        while let Some(p) = rest.find("](") {
            let after = &rest[p + 2..];
            let Some(end) = after.find(')') else { break };
            let target = after[..end].split_whitespace().next().unwrap_or("");
            out.push((i + 1, target.to_string()));
            rest = &after[end..];
        }
    }
    out
}

#[test]
fn every_link_in_the_readme_and_docs_resolves_inside_the_repository() {
    let root = root().canonicalize().expect("root");
    let pages = pages();
    let by_path: BTreeMap<String, String> = pages.iter().cloned().collect();
    let mut failures = Vec::new();
    let mut n = 0;
    for (page, text) in &pages {
        for (line, target) in links(text) {
            if target.starts_with("http://") || target.starts_with("https://") {
                continue;
            }
            n += 1;
            let (file, anchor) = target.split_once('#').unwrap_or((&target, ""));
            let base = Path::new(page).parent().unwrap_or(Path::new(""));
            let path = if file.is_empty() {
                root.join(page)
            } else {
                root.join(base).join(file)
            };
            let Ok(real) = path.canonicalize() else {
                failures.push(format!("{page}:{line}: {target}: no such file"));
                continue;
            };
            if !real.starts_with(&root) {
                failures.push(format!("{page}:{line}: {target}: outside the repository"));
                continue;
            }
            if !anchor.is_empty() {
                let key = relative(&real);
                match by_path.get(&key) {
                    Some(t) if anchors(t).contains(anchor) => {}
                    Some(_) => {
                        failures.push(format!("{page}:{line}: {target}: no heading #{anchor}"))
                    }
                    None => {}
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(n > 20, "only {n} links");
}

#[test]
fn the_readme_is_short() {
    let n = read(&root().join("README.md")).lines().count();
    assert!(
        n <= 320,
        "README.md has {n} lines; the detail belongs in docs/"
    );
}

#[test]
fn the_docs_pages_exist() {
    for p in [
        "method.md",
        "claims.md",
        "validation.md",
        "stability.md",
        "performance.md",
        "recordings.md",
        "long-runs.md",
        "cluster.md",
        "scenes.md",
        "architecture.md",
    ] {
        assert!(root().join("docs").join(p).is_file(), "docs/{p}");
    }
}

// ------------------------------------------------------------------- assets

/// Expands one level of `{a,b,c}` in each word that has it.
fn expand_braces(text: &str) -> String {
    let mut out = String::from(text);
    for word in text.split(|c: char| c.is_whitespace() || c == '`' || c == '(' || c == ')') {
        let (Some(open), Some(close)) = (word.find('{'), word.find('}')) else {
            continue;
        };
        if close < open {
            continue;
        }
        let (head, inner, tail) = (&word[..open], &word[open + 1..close], &word[close + 1..]);
        for alt in inner.split(',') {
            out.push('\n');
            out.push_str(&format!("{head}{alt}{tail}"));
        }
    }
    out
}

#[test]
fn every_figure_and_study_in_assets_is_used() {
    // What may use a file: the README and docs/, and the scripts, tests and
    // sources that read or write it.
    let mut corpus = String::new();
    for (_, text) in pages() {
        corpus.push_str(&text);
    }
    for dir in [
        "tests",
        "src",
        "assets/bench",
        "assets/slurm",
        "assets/viewer",
    ] {
        for p in files_under(&root().join(dir)) {
            if let Ok(t) = std::fs::read_to_string(&p) {
                corpus.push_str(&t);
            }
        }
    }
    let corpus = expand_braces(&corpus);
    let mut orphans = Vec::new();
    for dir in ["assets/figures", "assets/studies"] {
        for p in files_under(&root().join(dir)) {
            let rel = relative(&p);
            // A file is used when its path appears, or a folder holding it
            // is named (`assets/studies/<folder>/`) as the place of its raw
            // outputs.
            let named = corpus.contains(&rel)
                || rel
                    .match_indices('/')
                    .skip(2)
                    .any(|(i, _)| corpus.contains(&rel[..=i]));
            if !named {
                orphans.push(rel);
            }
        }
    }
    assert!(
        orphans.is_empty(),
        "files under assets/ that no page, script or test uses (git rm them, or cite them):\n{}",
        orphans.join("\n")
    );
}

// ------------------------------------------------------------------ history

/// Text files of the repository a user reads: README.md, CHANGELOG.md,
/// docs/, src/, tests/, assets/.
fn text_files() -> Vec<PathBuf> {
    let mut out = vec![root().join("README.md"), root().join("CHANGELOG.md")];
    for dir in ["docs", "src", "tests", "assets"] {
        out.extend(files_under(&root().join(dir)));
    }
    out.retain(|p| p.is_file());
    out
}

/// Words that speak of how the project was made, written in pieces so
/// that this file does not match itself.
fn history_words() -> Vec<String> {
    vec![
        ["iss", "ue "].concat(),
        ["sess", "ion "].concat(),
        ["../", "shared"].concat(),
        ["/work/", "shared"].concat(),
        ["engin", "eer"].concat(),
    ]
}

/// The first place in `text` where a history word occurs; a word that ends
/// in a space counts only before a digit (a numbered work item).
fn history_in(text: &str) -> Option<(usize, String)> {
    let lower = text.to_lowercase();
    for w in history_words() {
        for (i, _) in lower.match_indices(&w) {
            let next = lower[i + w.len()..].chars().next();
            if w.ends_with(' ') && !next.is_some_and(|c| c.is_ascii_digit()) {
                continue;
            }
            let line = lower[..i].lines().count().max(1);
            let end = lower[i..].find('\n').map_or(lower.len(), |e| i + e);
            return Some((line, text.get(i..end).unwrap_or("").to_string()));
        }
    }
    None
}

#[test]
fn no_text_speaks_of_how_the_project_was_made() {
    let mut found = Vec::new();
    for p in text_files() {
        let Ok(text) = std::fs::read_to_string(&p) else {
            continue; // not text
        };
        if let Some((line, what)) = history_in(&text) {
            found.push(format!("{}:{line}: {what}", relative(&p)));
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n"));
}

#[test]
fn the_history_check_catches_its_words() {
    let issue = ["as in is", "sue 12"].concat();
    let session = ["made in Ses", "sion 4"].concat();
    let shared = ["see ../", "shared/spec"].concat();
    for t in [issue, session, shared] {
        assert!(history_in(&t).is_some(), "{t}");
    }
    assert!(history_in(&["an is", "sue of scale"].concat()).is_none());
}

#[test]
fn figures_in_the_docs_name_no_day() {
    // A figure names its machine and command, not the day it was measured.
    let mut found = Vec::new();
    for (page, text) in pages() {
        for (i, line) in text.lines().enumerate() {
            let b = line.as_bytes();
            let dated = b.windows(10).any(|w| {
                w[..4].iter().all(u8::is_ascii_digit)
                    && w[4] == b'-'
                    && w[5..7].iter().all(u8::is_ascii_digit)
                    && w[7] == b'-'
                    && w[8..].iter().all(u8::is_ascii_digit)
                    && w.starts_with(b"20")
            });
            if dated {
                found.push(format!("{page}:{}: {line}", i + 1));
            }
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n"));
}
