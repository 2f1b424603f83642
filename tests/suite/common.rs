//! Helpers shared by the integration tests (the `common` module of
//! tests/suite/main.rs).

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A directory under the system temporary directory, removed when dropped.
/// (Written here rather than taken from `tempfile`: a dev-dependency would
/// change feature unification and make `cargo test --release` rebuild much
/// of the dependency tree after `cargo build --release`.)
pub struct TempDir {
    path: PathBuf,
}

impl TempDir {
    /// The directory's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// A new, empty directory unique to this process and call (a test that
/// cannot make one fails here).
pub fn tempdir() -> TempDir {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let path =
        std::env::temp_dir().join(format!("ibrod-test-{}-{}-{}", std::process::id(), n, nanos));
    std::fs::create_dir_all(&path)
        .unwrap_or_else(|e| panic!("cannot make {}: {e}", path.display()));
    TempDir { path }
}

/// `--set`s that make a preset small and quick: 16³, the kernel it fits,
/// 24 points.
pub const SMALL: [&str; 6] = [
    "--set",
    "fluid.grid=16",
    "--set",
    "kernel.width=0.625",
    "--set",
    "rod.points=24",
];

/// Runs the ibrod binary in `dir` with `args` and waits for it.
pub fn ibrod(dir: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("spawn ibrod")
}

/// [`ibrod`], failing the test (with ibrod's stderr) unless it succeeded.
pub fn ibrod_ok(dir: &Path, args: &[&str]) -> std::process::Output {
    let out = ibrod(dir, args);
    assert!(
        out.status.success(),
        "ibrod {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The width, height and RGB bytes of the PNG at `path` (ibrod writes RGB).
pub fn decode_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::fs::File::open(path).expect("open png");
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("png frame");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// The preset `preset` with `base` and then `sets` applied (`KEY=VALUE`
/// each), validated: the small scenes the tests run.
pub fn preset_with(preset: &str, base: &[&str], sets: &[&str]) -> ibrod::scene::ValidScene {
    let mut s = ibrod::scene::Scene::load(preset).expect("preset");
    for a in base.iter().chain(sets) {
        s.set(a).unwrap_or_else(|e| panic!("{a}: {e}"));
    }
    s.validate().expect("valid")
}
