//! `ibrod export`: a recording's numbers in CSV, NumPy (.npz) and Parquet
//! files, read back by readers of each format and checked value for value
//! against the recording; the pieces of a resumed run export as the run
//! that never stopped; ranges and `--every`; refusals in one line.
//!
//! The CSV is read by splitting lines (the files hold numbers and names
//! only); the `.npz` by a zip and `.npy` reader written here from the two
//! formats' specifications, independently of the writer (the central
//! directory, each entry's CRC-32, the `.npy` header's dictionary); the
//! Parquet file by the Apache `parquet` crate's Arrow reader.

use crate::common;

use ibrod::playback::{read_recording, Recording};
use ibrod::record::schema::{Quantity, FIELDS};
use std::collections::BTreeMap;
use std::path::Path;

/// Runs the small loop scene for `steps` steps into `out`, the rod drawn
/// every 4 steps, with `extra` arguments.
fn run(dir: &Path, out: &str, steps: &str, extra: &[&str]) {
    let mut args = vec!["run", "loop"];
    args.extend_from_slice(&common::SMALL);
    args.extend_from_slice(&["--set", "record.every=4", "--steps", steps]);
    args.extend_from_slice(&["--quiet", "--out", out]);
    args.extend_from_slice(extra);
    common::ibrod_ok(dir, &args);
}

/// A CSV file as its header and rows of fields.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("read csv");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(String::from)
        .collect();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect::<Vec<_>>())
        .collect();
    for r in &rows {
        assert_eq!(r.len(), header.len(), "a row of the header's width");
    }
    (header, rows)
}

/// One `.npy` array: its dtype, shape and raw little-endian data.
#[derive(Debug)]
struct Npy {
    descr: String,
    shape: Vec<usize>,
    data: Vec<u8>,
}

impl Npy {
    fn f64s(&self) -> Vec<f64> {
        assert_eq!(self.descr, "<f8");
        self.data
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
            .collect()
    }

    fn i64s(&self) -> Vec<i64> {
        assert_eq!(self.descr, "<i8");
        self.data
            .chunks_exact(8)
            .map(|b| i64::from_le_bytes(b.try_into().unwrap()))
            .collect()
    }
}

fn u16_at(b: &[u8], i: usize) -> usize {
    u16::from_le_bytes([b[i], b[i + 1]]) as usize
}

fn u32_at(b: &[u8], i: usize) -> usize {
    u32::from_le_bytes(b[i..i + 4].try_into().unwrap()) as usize
}

/// The value of `key` in a `.npy` header dictionary such as
/// `{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }`.
fn dict_value<'a>(dict: &'a str, key: &str) -> &'a str {
    let start = dict.find(&format!("'{key}': ")).expect(key) + key.len() + 4;
    let rest = &dict[start..];
    let end = if rest.starts_with('(') {
        rest.find(')').expect("a tuple") + 1
    } else {
        rest.find(',').expect("a comma")
    };
    &rest[..end]
}

/// An `.npz` file read from its zip central directory: every entry's
/// name, stored (method 0) with a matching CRC-32, parsed as `.npy`.
fn read_npz(path: &Path) -> BTreeMap<String, Npy> {
    let z = std::fs::read(path).expect("read npz");
    let eocd = z.len() - 22;
    assert_eq!(u32_at(&z, eocd), 0x0605_4b50, "end of central directory");
    let (count, cd_offset) = (u16_at(&z, eocd + 10), u32_at(&z, eocd + 16));
    let mut arrays = BTreeMap::new();
    let mut p = cd_offset;
    for _ in 0..count {
        assert_eq!(u32_at(&z, p), 0x0201_4b50, "central directory entry");
        let method = u16_at(&z, p + 10);
        let crc = u32_at(&z, p + 16) as u32;
        let size = u32_at(&z, p + 20);
        let name_len = u16_at(&z, p + 28);
        let extra = u16_at(&z, p + 30) + u16_at(&z, p + 32);
        let local = u32_at(&z, p + 42);
        let name = String::from_utf8(z[p + 46..p + 46 + name_len].to_vec()).unwrap();
        p += 46 + name_len + extra;
        assert_eq!(method, 0, "{name}: stored");
        assert_eq!(u32_at(&z, local), 0x0403_4b50, "{name}: local header");
        let start = local + 30 + u16_at(&z, local + 26) + u16_at(&z, local + 28);
        let npy = &z[start..start + size];
        assert_eq!(crc32fast::hash(npy), crc, "{name}: CRC-32");
        assert_eq!(&npy[..6], b"\x93NUMPY", "{name}: magic");
        let header_len = u16_at(npy, 8);
        assert_eq!((10 + header_len) % 16, 0, "{name}: aligned data");
        let dict = std::str::from_utf8(&npy[10..10 + header_len]).unwrap();
        assert_eq!(dict_value(dict, "fortran_order"), "False");
        let shape: Vec<usize> = dict_value(dict, "shape")
            .trim_matches(|c| c == '(' || c == ')')
            .split(',')
            .filter(|s| !s.trim().is_empty())
            .map(|s| s.trim().parse().expect("a dimension"))
            .collect();
        let descr = dict_value(dict, "descr").trim_matches('\'').to_string();
        let data = npy[10 + header_len..].to_vec();
        let item = if let Some(chars) = descr.strip_prefix("<U") {
            4 * chars.parse::<usize>().unwrap()
        } else {
            8
        };
        assert_eq!(data.len(), item * shape.iter().product::<usize>(), "{name}");
        let key = name.strip_suffix(".npy").expect("a .npy entry").to_string();
        arrays.insert(key, Npy { descr, shape, data });
    }
    arrays
}

/// A Parquet file's columns by name (Int64 as f64 where asked), with nulls
/// as `None`, and each column's `unit`.
type Columns = BTreeMap<String, (Vec<Option<f64>>, Option<String>)>;

fn read_parquet(path: &Path) -> (Columns, BTreeMap<String, String>) {
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    use rerun::external::arrow::array::{Array, Float64Array, Int64Array};
    let file = std::fs::File::open(path).expect("open parquet");
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).expect("a parquet file");
    let kv: BTreeMap<String, String> = builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .into_iter()
        .flatten()
        .map(|kv| (kv.key.clone(), kv.value.clone().unwrap_or_default()))
        .collect();
    let mut cols: Columns = BTreeMap::new();
    for batch in builder.build().expect("reader") {
        let batch = batch.expect("a batch");
        let schema = batch.schema();
        for (f, a) in schema.fields().iter().zip(batch.columns()) {
            let values: Vec<Option<f64>> =
                if let Some(a) = a.as_any().downcast_ref::<Float64Array>() {
                    (0..a.len())
                        .map(|i| a.is_valid(i).then(|| a.value(i)))
                        .collect()
                } else if let Some(a) = a.as_any().downcast_ref::<Int64Array>() {
                    (0..a.len())
                        .map(|i| a.is_valid(i).then(|| a.value(i) as f64))
                        .collect()
                } else {
                    panic!("{}: an unexpected type {:?}", f.name(), f.data_type())
                };
            let entry = cols
                .entry(f.name().clone())
                .or_insert_with(|| (Vec::new(), f.metadata().get("unit").cloned()));
            entry.0.extend(values);
        }
    }
    (cols, kv)
}

/// The point table of `rec` as its readers should see it: per column,
/// a value per (frame, point), `None` for an open rod's last point's strain.
fn expected_points(rec: &Recording) -> BTreeMap<&'static str, Vec<Option<f64>>> {
    let mut cols: BTreeMap<&'static str, Vec<Option<f64>>> = BTreeMap::new();
    let names = [
        "x", "y", "z", "d1x", "d1y", "d1z", "d2x", "d2y", "d2z", "d3x", "d3y", "d3z",
    ];
    for f in &rec.geometry {
        for (k, x) in f.positions.iter().enumerate() {
            let d = f.triads[k];
            let mut v = vec![x.x, x.y, x.z];
            for c in [d.x_axis, d.y_axis, d.z_axis] {
                v.extend(c.to_array());
            }
            cols.entry("step").or_default().push(Some(f.step as f64));
            cols.entry("time").or_default().push(Some(f.time));
            cols.entry("point").or_default().push(Some(k as f64));
            for (name, value) in names.iter().zip(v) {
                cols.entry(name).or_default().push(Some(value));
            }
            for (c, name) in ["omega1", "omega2", "omega3"].into_iter().enumerate() {
                cols.entry(name)
                    .or_default()
                    .push(f.strains.get(k).map(|s| s[c]));
            }
        }
    }
    cols
}

fn bits(v: &[Option<f64>]) -> Vec<Option<u64>> {
    v.iter().map(|x| x.map(f64::to_bits)).collect()
}

#[test]
fn each_format_reads_back_value_for_value() {
    let dir = common::tempdir();
    let d = dir.path();
    run(d, "r.mcap", "12", &[]);
    let rec = read_recording(&d.join("r.mcap")).expect("read");
    assert_eq!(rec.geometry.len(), 4, "steps 0, 4, 8, 12");
    let m = rec.geometry[0].positions.len();
    let expected = expected_points(&rec);

    // CSV, the point table: the long form, a row per frame and point, every
    // number at full precision.
    let out = common::ibrod_ok(d, &["export", "r.mcap", "-o", "p.csv"]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("4 frames of 24 points, steps 0..12"),
        "{said}"
    );
    let (header, rows) = read_csv(&d.join("p.csv"));
    assert_eq!(
        header.join(","),
        "step,time,point,x,y,z,d1x,d1y,d1z,d2x,d2y,d2z,d3x,d3y,d3z,omega1,omega2,omega3"
    );
    assert_eq!(rows.len(), 4 * m);
    for (j, name) in header.iter().enumerate() {
        let got: Vec<Option<f64>> = rows
            .iter()
            .map(|r| (!r[j].is_empty()).then(|| r[j].parse().expect("a number")))
            .collect();
        assert_eq!(bits(&got), bits(&expected[name.as_str()]), "csv {name}");
    }

    // CSV, the step table: a row per scalar row; the writhe only where it
    // was recorded (on the drawing's steps), empty elsewhere.
    common::ibrod_ok(
        d,
        &[
            "export",
            "r.mcap",
            "--fields",
            "energies,diagnostics",
            "-o",
            "s.csv",
        ],
    );
    let (header, rows) = read_csv(&d.join("s.csv"));
    assert_eq!(rows.len(), rec.scalars.len());
    let recorded: Vec<_> = FIELDS
        .iter()
        .filter(|f| rec.scalars.iter().any(|r| r.get(f.quantity).is_some()))
        .collect();
    assert_eq!(header.len(), 2 + recorded.len());
    assert!(header.contains(&"energy_twist".to_string()) && header.contains(&"twist".to_string()));
    assert!(
        !header.contains(&"linking".to_string()),
        "an open rod has none"
    );
    for (j, f) in recorded.iter().enumerate() {
        assert_eq!(header[2 + j], f.column());
        for (r, row) in rec.scalars.iter().zip(&rows) {
            let got = (!row[2 + j].is_empty()).then(|| row[2 + j].parse::<f64>().unwrap());
            assert_eq!(
                got.map(f64::to_bits),
                r.get(f.quantity).map(f64::to_bits),
                "csv {} at step {}",
                f.column(),
                r.step
            );
        }
    }
    let wr = header.iter().position(|h| h == "writhe").unwrap();
    let with_writhe: Vec<u64> = rec
        .scalars
        .iter()
        .zip(&rows)
        .filter(|(_, row)| !row[wr].is_empty())
        .map(|(r, _)| r.step)
        .collect();
    assert_eq!(with_writhe, [0, 4, 8, 12]);

    // NumPy: every part in one file, shaped by frame and point.
    common::ibrod_ok(d, &["export", "r.mcap", "-o", "all.npz"]);
    let npz = read_npz(&d.join("all.npz"));
    assert_eq!(npz["positions"].shape, [4, m, 3]);
    assert_eq!(npz["triads"].shape, [4, m, 3, 3]);
    assert_eq!(npz["strains"].shape, [4, m - 1, 3]);
    assert_eq!(npz["frame_step"].i64s(), [0, 4, 8, 12]);
    let pos = npz["positions"].f64s();
    let triads = npz["triads"].f64s();
    let strains = npz["strains"].f64s();
    for (i, f) in rec.geometry.iter().enumerate() {
        for k in 0..m {
            let at = (i * m + k) * 3;
            assert_eq!(pos[at..at + 3], f.positions[k].to_array(), "npz positions");
            for (c, dk) in [f.triads[k].x_axis, f.triads[k].y_axis, f.triads[k].z_axis]
                .iter()
                .enumerate()
            {
                let at = ((i * m + k) * 3 + c) * 3;
                assert_eq!(
                    triads[at..at + 3],
                    dk.to_array(),
                    "npz triads[{i}, {k}, {c}]"
                );
            }
        }
        for (k, s) in f.strains.iter().enumerate() {
            let at = (i * (m - 1) + k) * 3;
            assert_eq!(strains[at..at + 3], s.to_array(), "npz strains");
        }
    }
    let steps: Vec<i64> = rec.scalars.iter().map(|r| r.step as i64).collect();
    assert_eq!(npz["step"].i64s(), steps);
    for f in &recorded {
        let got = npz[&f.column()].f64s();
        for (r, v) in rec.scalars.iter().zip(got) {
            match r.get(f.quantity) {
                Some(x) => assert_eq!(x.to_bits(), v.to_bits(), "npz {}", f.column()),
                None => assert!(v.is_nan(), "npz {}: NaN where not recorded", f.column()),
            }
        }
    }
    assert!(npz["scene"].descr.starts_with("<U"));
    let scene: String = npz["scene"]
        .data
        .chunks_exact(4)
        .map(|b| char::from_u32(u32::from_le_bytes(b.try_into().unwrap())).unwrap())
        .collect();
    assert_eq!(scene.trim_end_matches('\0'), rec.facts.scene_toml);

    // Parquet, both tables, through the Apache reader; units in the
    // fields' metadata, the scene in the file's.
    common::ibrod_ok(d, &["export", "r.mcap", "-o", "p.parquet"]);
    let (cols, kv) = read_parquet(&d.join("p.parquet"));
    assert_eq!(cols.len(), 18);
    for (name, want) in &expected {
        assert_eq!(bits(&cols[*name].0), bits(want), "parquet {name}");
    }
    assert_eq!(cols["x"].1.as_deref(), Some("cm"));
    assert_eq!(cols["omega2"].1.as_deref(), Some("1/cm"));
    assert_eq!(cols["step"].1, None);
    assert_eq!(kv["ibrod.scene"], rec.facts.scene_toml);
    common::ibrod_ok(
        d,
        &[
            "export",
            "r.mcap",
            "--fields",
            "diagnostics",
            "-o",
            "s.parquet",
        ],
    );
    let (cols, _) = read_parquet(&d.join("s.parquet"));
    let writhe: Vec<Option<f64>> = rec
        .scalars
        .iter()
        .map(|r| r.get(Quantity::Writhe))
        .collect();
    assert_eq!(bits(&cols["writhe"].0), bits(&writhe), "parquet nulls");
    assert_eq!(cols["writhe"].1.as_deref(), Some("turns"));
    assert!(
        !cols.contains_key("energy_bend"),
        "energies were not asked for"
    );
}

#[test]
fn a_rerun_recording_exports_its_f32_values_widened() {
    let dir = common::tempdir();
    let d = dir.path();
    run(d, "r.rrd", "8", &[]);
    let rec = read_recording(&d.join("r.rrd")).expect("read");
    common::ibrod_ok(d, &["export", "r.rrd", "-o", "r.csv"]);
    let (header, rows) = read_csv(&d.join("r.csv"));
    let expected = expected_points(&rec);
    for (j, name) in header.iter().enumerate() {
        let got: Vec<Option<f64>> = rows
            .iter()
            .map(|r| (!r[j].is_empty()).then(|| r[j].parse().unwrap()))
            .collect();
        assert_eq!(bits(&got), bits(&expected[name.as_str()]), "{name}");
    }
    // The values were f32 in the file.
    let x = header.iter().position(|h| h == "x").unwrap();
    let v: f64 = rows[5][x].parse().unwrap();
    assert_eq!(v, v as f32 as f64);
}

#[test]
fn the_pieces_of_a_resumed_run_export_as_the_run_that_never_stopped() {
    let dir = common::tempdir();
    let d = dir.path();
    run(d, "part.mcap", "12", &["--checkpoint", "run.ckpt"]);
    common::ibrod_ok(
        d,
        &["run", "--resume", "run.ckpt", "--steps", "24", "--quiet"],
    );
    assert!(d.join("part-from-12.mcap").is_file());
    run(d, "whole.mcap", "24", &[]);
    for (out, fields) in [
        ("csv", "positions,triads,strains"),
        ("csv", "energies,diagnostics"),
        ("npz", "positions,triads,strains,energies,diagnostics"),
        ("parquet", "positions,strains"),
    ] {
        let a = format!("pieces.{out}");
        let b = format!("whole.{out}");
        // The pieces in either order.
        common::ibrod_ok(
            d,
            &[
                "export",
                "part-from-12.mcap",
                "part.mcap",
                "--fields",
                fields,
                "-o",
                &a,
            ],
        );
        common::ibrod_ok(d, &["export", "whole.mcap", "--fields", fields, "-o", &b]);
        let (pa, pb) = (
            std::fs::read(d.join(&a)).unwrap(),
            std::fs::read(d.join(&b)).unwrap(),
        );
        assert!(pa.len() > 1000, "{a}");
        assert!(
            pa == pb,
            "{fields} to .{out}: the pieces differ from the whole run"
        );
    }
    let (_, rows) = read_csv(&d.join("pieces.csv"));
    let steps: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    let expected: Vec<String> = (0..=24).map(|s| s.to_string()).collect();
    assert_eq!(steps, expected, "step 12 once");
}

#[test]
fn ranges_and_every_pick_the_rows() {
    let dir = common::tempdir();
    let d = dir.path();
    run(d, "r.mcap", "24", &[]);
    // Frames at 0, 4, ..., 24 (t = 0.08 s apart); t in [0.08, 0.4] s holds
    // 4..20, every second one of them 4, 12, 20.
    common::ibrod_ok(
        d,
        &[
            "export",
            "r.mcap",
            "--time",
            "0.08..0.4",
            "--every",
            "2",
            "-o",
            "a.npz",
        ],
    );
    let npz = read_npz(&d.join("a.npz"));
    assert_eq!(npz["frame_step"].i64s(), [4, 12, 20]);
    assert_eq!(npz["step"].i64s(), [4, 6, 8, 10, 12, 14, 16, 18, 20]);
    let time = npz["frame_time"].f64s();
    assert!((time[1] - 0.24).abs() < 1e-12, "{time:?}");
    // A step range with an open end; one step alone.
    common::ibrod_ok(d, &["export", "r.mcap", "--step", "17..", "-o", "b.npz"]);
    assert_eq!(read_npz(&d.join("b.npz"))["frame_step"].i64s(), [20, 24]);
    common::ibrod_ok(
        d,
        &[
            "export", "r.mcap", "--step", "8", "--fields", "energies", "-o", "c.csv",
        ],
    );
    let (_, rows) = read_csv(&d.join("c.csv"));
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0][0], "8");
}

#[test]
fn bad_exports_are_refused_in_one_line_and_write_nothing() {
    let dir = common::tempdir();
    let d = dir.path();
    run(d, "r.mcap", "4", &[]);
    // A Rerun file without triads or energies (an MCAP file's full state
    // always has the triads).
    run(
        d,
        "bare.rrd",
        "4",
        &["--set", "record.streams=[\"centerline\", \"diagnostics\"]"],
    );
    let cases: [(&[&str], &str); 8] = [
        (&["r.mcap", "-o", "x.txt"], "-o x.txt: unknown format"),
        (
            &["r.mcap", "--fields", "positions,energies", "-o", "x.csv"],
            "--fields positions,energies: a .csv or .parquet file holds one table",
        ),
        (
            &["r.mcap", "--fields", "speed", "-o", "x.csv"],
            "unknown field \"speed\"",
        ),
        (
            &["r.mcap", "--every", "0", "-o", "x.csv"],
            "--every 0: must be a whole number >= 1",
        ),
        (
            &["r.mcap", "--time", "5..6", "-o", "x.csv"],
            "no geometry frame in the range",
        ),
        (
            &["r.mcap", "--step", "9..3", "-o", "x.csv"],
            "--step 9..3: the range ends",
        ),
        (&["bare.rrd", "-o", "x.csv"], "holds no triads"),
        (
            &["bare.rrd", "--fields", "energies", "-o", "x.parquet"],
            "--fields energies: the recording holds none",
        ),
    ];
    for (args, says) in cases {
        let mut all = vec!["export"];
        all.extend_from_slice(args);
        let out = common::ibrod(d, &all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    for f in ["x.txt", "x.csv", "x.parquet"] {
        assert!(!d.join(f).exists(), "{f} written");
    }
}

#[test]
fn the_analysis_page_quotes_each_snippet_in_full() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let page = std::fs::read_to_string(root.join("docs/analysis.md")).expect("docs/analysis.md");
    let mut quoted = 0;
    for entry in std::fs::read_dir(root.join("assets/analysis")).expect("assets/analysis") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|x| x == "py") {
            let text = std::fs::read_to_string(&path).expect("a snippet");
            assert!(
                page.contains(&format!("```python\n{text}```\n")),
                "docs/analysis.md does not quote {} as it is",
                path.display()
            );
            quoted += 1;
        }
    }
    assert_eq!(quoted, 4, "the snippets of docs/analysis.md");
}
