//! `ibrod bench`: the time of a real step, by stage, against its FFT floor,
//! and beside it the step of the same scene with the creeping-flow engine
//! (docs/stokes.md).

use crate::fluid::VectorKernels;
use crate::model::{Model, Scheme, Stage};
use crate::record::live::{LiveStream, LiveTarget, ServeOptions};
use crate::record::{open_live_recorder, open_recorder, Frame, Recorder, Streams};
use crate::scene::{Scene, ValidScene};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Cells per side.
    pub grid: usize,
    /// Rod points.
    pub points: usize,
    /// Worker threads.
    pub threads: usize,
    /// Timed steps (after warm-up).
    pub steps: usize,
    /// Warm-up steps.
    pub warmup: usize,
    /// Also time recording into temporary .rrd and .mcap files, and the
    /// step streaming live beside the step without ([`time_live`]).
    pub recording: bool,
    /// Time-stepping scheme.
    pub scheme: Scheme,
    /// Further `KEY=VALUE` overrides of the scene (e.g. `fluid.advection=off`).
    pub sets: Vec<String>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            grid: 64,
            points: 120,
            threads: 1,
            steps: 40,
            warmup: 5,
            recording: true,
            scheme: Scheme::Euler,
            sets: Vec::new(),
        }
    }
}

/// Medians of one benchmark, in seconds.
#[derive(Clone, Debug)]
pub struct BenchReport {
    /// The options measured.
    pub options: BenchOptions,
    /// Median wall time of one step, s.
    pub step: f64,
    /// Median per stage, s, in [`Stage::ALL`] order.
    pub stages: Vec<(&'static str, f64)>,
    /// Median time of recording one frame (diagnostics + both sinks at the
    /// default cadence), s per step.
    pub recording: Option<f64>,
    /// The step with a live stream to a connected receiver and without
    /// ([`time_live`]).
    pub live: Option<LiveBench>,
    /// Median time of the step's transforms (3 forward + 3 inverse per fluid
    /// solve, [`Scheme::fluid_solves`] solves), s.
    pub fft_floor: f64,
    /// Median forward and inverse single 3D transform, s.
    pub fft_single: (f64, f64),
    /// Median over steps of the step's time over the floor timed right
    /// after it.
    pub step_over_floor: f64,
    /// Time step of the scene, s.
    pub dt: f64,
    /// Peak resident memory of the process, bytes.
    pub peak_memory: u64,
    /// The forms of the grid's vector kernels the step ran.
    pub vector_kernels: VectorKernels,
    /// The same scene's step with the creeping-flow engine
    /// (`fluid.model = "stokes"`, the default blob); no stages and NaN
    /// times for `trapezoidal`, which that engine does not run.
    pub stokes: StokesBench,
}

/// The step of a run streaming live and of the same run without, s.
#[derive(Clone, Copy, Debug)]
pub struct LiveBench {
    /// Median over blocks of the mean step, streaming, s.
    pub with: f64,
    /// The same without the stream, s.
    pub without: f64,
    /// Median over pairs of blocks of the ratio with / without.
    pub ratio: f64,
    /// Pairs of blocks of [`LIVE_BLOCK`] steps.
    pub pairs: usize,
}

/// Steps in a block of [`time_live`] (a run draws the rod every 10 steps).
pub const LIVE_BLOCK: usize = 10;

/// Medians of the creeping-flow engine's step, in seconds.
#[derive(Clone, Debug)]
pub struct StokesBench {
    /// Blob `ε`, cm.
    pub blob: f64,
    /// Median wall time of one step, s.
    pub step: f64,
    /// Median per stage the engine runs, s.
    pub stages: Vec<(&'static str, f64)>,
    /// Its time step (`safety ×` its stable estimate), s.
    pub dt: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return 0.0;
    }
    v[v.len() / 2]
}

/// Peak resident set size (`VmHWM`) of this process, bytes (0 where unknown).
pub fn peak_memory() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .map(|l| l.to_string())
        })
        .and_then(|l| {
            l.split_whitespace()
                .nth(1)
                .and_then(|k| k.parse::<u64>().ok())
        })
        .map(|kb| kb * 1024)
        .unwrap_or(0)
}

/// The step the benchmark takes with `scheme`, s: the step each scheme runs
/// the loop scene stably at c = h on 64³ (docs/validation.md, "The time step and the
/// scheme"), euler 0.01 s, midpoint the default 0.02 s and
/// trapezoidal 0.01 s (its limit there is 0.017 s). Every scheme then does
/// one fluid solve per 0.01 s of simulated time, so the steps compare at
/// equal cost per simulated second. `--set time.step=…` overrides it.
pub fn bench_step(scheme: Scheme) -> f64 {
    match scheme {
        Scheme::Euler | Scheme::Trapezoidal => 0.01,
        Scheme::Midpoint => 0.02,
    }
}

/// The loop scene at the benchmark's size (c = h), at [`bench_step`].
pub fn bench_scene(opts: &BenchOptions) -> Result<ValidScene, crate::error::SceneError> {
    let mut scene = Scene::load("loop")?;
    scene.set(&format!("fluid.grid={}", opts.grid))?;
    scene.set("kernel.width=\"1h\"")?;
    scene.set(&format!("rod.points={}", opts.points))?;
    scene.set(&format!("time.scheme={}", opts.scheme.name()))?;
    scene.set(&format!("time.step={}", bench_step(opts.scheme)))?;
    for set in &opts.sets {
        scene.set(set)?;
    }
    scene.validate()
}

/// The benchmark's scene with the fluid model `model` (`fluid.model`):
/// the same rod, scheme and overrides in both engines.
pub fn bench_scene_with(
    opts: &BenchOptions,
    model: &str,
) -> Result<ValidScene, crate::error::SceneError> {
    let mut with = opts.clone();
    with.sets.push(format!("fluid.model={model}"));
    bench_scene(&with)
}

/// Runs the benchmark in a pool of `opts.threads` threads.
pub fn bench(opts: &BenchOptions) -> Result<BenchReport, Box<dyn std::error::Error + Send + Sync>> {
    let scene = bench_scene_with(opts, "navier-stokes")?;
    // The creeping-flow engine runs `euler` and `midpoint` only.
    let stokes = match opts.scheme {
        Scheme::Trapezoidal => None,
        _ => Some(bench_scene_with(opts, "stokes")?),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()?;
    pool.install(|| {
        let mut report = measure(opts, &scene)?;
        if let Some(stokes) = &stokes {
            report.stokes = measure_stokes(opts, stokes);
        }
        Ok(report)
    })
}

/// The creeping-flow step of `scene`: `opts.warmup` steps, then the
/// median of `opts.steps` timed ones.
fn measure_stokes(opts: &BenchOptions, scene: &ValidScene) -> StokesBench {
    let dt = crate::time_step::AUTO_SAFETY * crate::time_step::stable_time_step(&scene.model);
    let mut model = Model::new(scene.model);
    for _ in 0..opts.warmup {
        if crate::interrupt::requested() {
            break;
        }
        model.step(dt);
    }
    let runs = model.stages();
    let mut steps = Vec::with_capacity(opts.steps);
    let mut stages = vec![Vec::with_capacity(opts.steps); runs.len()];
    for _ in 0..opts.steps {
        // A signal ends the timing after this step (the caller drops the report).
        if crate::interrupt::requested() {
            break;
        }
        model.set_timing(true);
        let t0 = Instant::now();
        model.step(dt);
        steps.push(t0.elapsed().as_secs_f64());
        let times = model.timings().copied().unwrap_or_default();
        for (k, s) in runs.iter().enumerate() {
            stages[k].push(times.get(*s).as_secs_f64());
        }
        model.set_timing(false);
    }
    StokesBench {
        blob: scene.model.stokes_blob().unwrap_or(f64::NAN),
        step: median(steps),
        stages: runs
            .iter()
            .zip(stages)
            .map(|(s, v)| (s.name(), median(v)))
            .collect(),
        dt,
    }
}

fn measure(
    opts: &BenchOptions,
    scene: &ValidScene,
) -> Result<BenchReport, Box<dyn std::error::Error + Send + Sync>> {
    let dt = match scene.time_step {
        crate::time_step::TimeStep::Fixed(dt) => dt,
        crate::time_step::TimeStep::Auto { safety } => {
            safety * crate::time_step::stable_time_step(&scene.model)
        }
        crate::time_step::TimeStep::Limit { safety } => {
            safety * crate::time_step::linear_stable_step(&scene.model)
        }
    };
    let mut model = Model::new(scene.model);
    for _ in 0..opts.warmup {
        if crate::interrupt::requested() {
            break;
        }
        model.step(dt);
    }
    let runs = model.stages();
    let mut steps = Vec::with_capacity(opts.steps);
    let mut stages = vec![Vec::with_capacity(opts.steps); Stage::ALL.len()];
    // The FFT floor: the transforms one step must do, same plans and
    // buffers, timed after each step so that step and floor see the same
    // machine (the ratio is taken pair by pair). The floor's transforms
    // overwrite only the right-hand side and the spectra, which the next
    // step rebuilds; the velocity is untouched.
    let mut floor = Vec::with_capacity(opts.steps);
    let mut ratios = Vec::with_capacity(opts.steps);
    let mut fwd = Vec::new();
    let mut inv = Vec::new();
    let Some(fluid) = model.fluid() else {
        return Err("the immersed boundary step needs fluid.model = navier-stokes".into());
    };
    let vector_kernels = fluid.vector_kernels();
    let mut real = fluid.velocity().comps[0].clone();
    for _ in 0..opts.steps {
        // A signal ends the timing after this step (the caller drops the report).
        if crate::interrupt::requested() {
            break;
        }
        model.set_timing(true);
        let t0 = Instant::now();
        model.step(dt);
        let step = t0.elapsed().as_secs_f64();
        steps.push(step);
        let times = model.timings().copied().unwrap_or_default();
        for (k, d) in times.total.iter().enumerate() {
            stages[k].push(d.as_secs_f64());
        }
        model.set_timing(false);
        let Some(fluid) = model.fluid_mut() else {
            break;
        };
        let (fft, rhs, spec) = fluid.transforms_mut();
        let t0 = Instant::now();
        for (comp, s) in rhs.comps.iter_mut().zip(spec.iter_mut()) {
            let t = Instant::now();
            fft.forward(comp, s);
            fwd.push(t.elapsed().as_secs_f64());
        }
        for s in spec.iter_mut() {
            let t = Instant::now();
            fft.inverse(s, &mut real);
            inv.push(t.elapsed().as_secs_f64());
        }
        let f = t0.elapsed().as_secs_f64() * opts.scheme.fluid_solves() as f64;
        floor.push(f);
        ratios.push(step / f);
    }
    let recording = if opts.recording {
        Some(time_recording(&mut model, scene, dt, opts.steps)?)
    } else {
        None
    };
    let live = if opts.recording {
        Some(time_live(&mut model, scene, dt, opts.steps)?)
    } else {
        None
    };
    Ok(BenchReport {
        options: opts.clone(),
        step: median(steps),
        stages: Stage::ALL
            .iter()
            .zip(stages)
            .filter(|(s, _)| runs.contains(s))
            .map(|(s, v)| (s.name(), median(v)))
            .collect(),
        recording,
        live,
        fft_floor: median(floor),
        fft_single: (median(fwd), median(inv)),
        step_over_floor: median(ratios),
        dt,
        peak_memory: peak_memory(),
        vector_kernels,
        stokes: StokesBench {
            blob: f64::NAN,
            step: f64::NAN,
            stages: Vec::new(),
            dt: f64::NAN,
        },
    })
}

fn time_recording(
    model: &mut Model,
    scene: &ValidScene,
    dt: f64,
    steps: usize,
) -> Result<f64, Box<dyn std::error::Error + Send + Sync>> {
    let dir = std::env::temp_dir().join(format!("ibrod-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let mut info = scene.run_facts();
    info.streams = Streams::default();
    let mut recs: Vec<Box<dyn Recorder>> = vec![
        open_recorder(&dir.join("bench.rrd"))?,
        open_recorder(&dir.join("bench.mcap"))?,
    ];
    for r in recs.iter_mut() {
        r.begin(&info)?;
    }
    let mut times = Vec::with_capacity(steps);
    let mat = model.config().material;
    for k in 0..steps {
        if crate::interrupt::requested() {
            break;
        }
        model.step(dt);
        let t0 = Instant::now();
        // As in a run: the topology (exact writhe, contacts) at geometry frames.
        let geometry = scene
            .schedules
            .record
            .drawing
            .steps()
            .is_some_and(|n| (k as u64).is_multiple_of(n));
        let diag = crate::diagnostics::diagnostics(
            model.rod(),
            model.loads(),
            mat.intrinsic.z,
            model.kernel().width,
            geometry,
        );
        let energies = crate::record::Energies {
            elastic: model.elastic_energy(),
            kinetic: model.kinetic_energy(),
        };
        let frame = Frame {
            step: model.steps(),
            time: model.time(),
            dt,
            rod: model.rod(),
            loads: model.loads(),
            energies,
            diagnostics: diag,
            scalars: true,
            drawing: geometry,
            state: geometry,
        };
        for r in recs.iter_mut() {
            r.record(&frame)?;
        }
        times.push(t0.elapsed().as_secs_f64());
    }
    let t0 = Instant::now();
    for r in recs.iter_mut() {
        r.finish(&crate::record::RunEnd {
            step: model.steps(),
            time: model.time(),
            error: None,
        })?;
    }
    let finish = t0.elapsed().as_secs_f64() / steps as f64;
    drop(recs);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(median(times) + finish)
}

/// The step of a run that streams live to a connected receiver, beside
/// the same run's step without: blocks of [`LIVE_BLOCK`] steps, taken in
/// turn (ABBA), each step computing its frame's diagnostics as a run does
/// (the rod drawn on a block's first step, scalars on every step); a
/// streaming block also sends its frames and waits for the receiver to
/// have them. The receiver is the SDK's gRPC server on 127.0.0.1 in this
/// process, which the stream connects to over gRPC as to a viewer.
fn time_live(
    model: &mut Model,
    scene: &ValidScene,
    dt: f64,
    steps: usize,
) -> Result<LiveBench, Box<dyn std::error::Error + Send + Sync>> {
    let server = LiveStream::open(
        &LiveTarget::Serve(ServeOptions {
            bind: std::net::IpAddr::from([127, 0, 0, 1]),
            grpc_port: 0,
            web_port: None,
            memory_limit: crate::record::live::DEFAULT_SERVER_MEMORY_LIMIT.to_string(),
        }),
        |_| {},
    )?;
    let url = server.endpoints().grpc.clone().unwrap_or_default();
    let client = LiveStream::open(&LiveTarget::Connect(url), |_| {})?;
    let link = client.link();
    let mut live = open_live_recorder(&link);
    let mut info = scene.run_facts();
    info.streams = Streams::default();
    live.begin(&info)?;
    let wait = std::time::Duration::from_secs(30);
    if !link.drain(wait) {
        return Err("bench: the live stream's receiver on 127.0.0.1 did not answer".into());
    }
    let mat = model.config().material;
    let pairs = (steps / LIVE_BLOCK).max(2);
    let (mut with, mut without, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for p in 0..pairs {
        let mut pair = [0.0; 2];
        for streaming in [p % 2 == 0, p % 2 == 1] {
            let t0 = Instant::now();
            for k in 0..LIVE_BLOCK {
                model.step(dt);
                let drawing = k == 0;
                let diag = crate::diagnostics::diagnostics(
                    model.rod(),
                    model.loads(),
                    mat.intrinsic.z,
                    model.kernel().width,
                    drawing,
                );
                let frame = Frame {
                    step: model.steps(),
                    time: model.time(),
                    dt,
                    rod: model.rod(),
                    loads: model.loads(),
                    energies: crate::record::Energies {
                        elastic: model.elastic_energy(),
                        kinetic: model.kinetic_energy(),
                    },
                    diagnostics: diag,
                    scalars: true,
                    drawing,
                    state: drawing,
                };
                if streaming {
                    live.record(&frame)?;
                }
            }
            if streaming {
                live.flush()?;
                link.drain(wait);
            }
            pair[usize::from(!streaming)] = t0.elapsed().as_secs_f64() / LIVE_BLOCK as f64;
        }
        with.push(pair[0]);
        without.push(pair[1]);
        ratios.push(pair[0] / pair[1]);
    }
    live.finish(&crate::record::RunEnd {
        step: model.steps(),
        time: model.time(),
        error: None,
    })?;
    if link.gone() {
        return Err("bench: the live stream's receiver on 127.0.0.1 went away".into());
    }
    drop(live);
    client.close(wait);
    server.close(wait);
    Ok(LiveBench {
        with: median(with),
        without: median(without),
        ratio: median(ratios),
        pairs,
    })
}

/// The name `ibrod bench` reports the grid's vector kernels by.
pub fn vector_kernels_name(kernels: VectorKernels) -> &'static str {
    match kernels {
        VectorKernels::Avx512f => "avx512f",
        VectorKernels::Avx2 => "avx2",
        VectorKernels::Portable => "portable",
    }
}

impl BenchReport {
    /// A table for the terminal.
    pub fn text(&self) -> String {
        let o = &self.options;
        let ms = |s: f64| s * 1e3;
        let mut out = format!(
            "bench: loop scene, {} scheme, {}³ grid, {} points, c = h, {} thread(s), median of {} steps, vector kernels {}{}\n",
            o.scheme.name(),
            o.grid,
            o.points,
            o.threads,
            o.steps,
            vector_kernels_name(self.vector_kernels),
            if o.sets.is_empty() {
                String::new()
            } else {
                format!(", --set {}", o.sets.join(" --set "))
            }
        );
        for (name, t) in &self.stages {
            out += &format!(
                "  {name:<20} {:>9.3} ms  {:>5.1} %\n",
                ms(*t),
                100.0 * t / self.step
            );
        }
        out += &format!("  {:<20} {:>9.3} ms\n", "step", ms(self.step));
        if let Some(r) = self.recording {
            out += &format!(
                "  {:<20} {:>9.3} ms per step (rrd + mcap, geometry every {} steps)\n",
                "recording",
                ms(r),
                10
            );
        }
        if let Some(l) = self.live {
            out += &format!(
                "  {:<20} {:>9.3} ms per step streaming live to a receiver on 127.0.0.1 (gRPC), {:.3} ms without: {:+.1} % (median of {} ABBA pairs of {}-step blocks)\n",
                "live view",
                ms(l.with),
                ms(l.without),
                100.0 * (l.ratio - 1.0),
                l.pairs,
                LIVE_BLOCK
            );
        }
        out += &format!(
            "  FFT floor ({} × (3 fwd + 3 inv)) {:.3} ms  (one forward {:.3} ms, one inverse {:.3} ms)\n",
            o.scheme.fluid_solves(),
            ms(self.fft_floor),
            ms(self.fft_single.0),
            ms(self.fft_single.1)
        );
        out += &format!(
            "  {:.2} steps/s, {:.3} simulated s per wall s (dt = {} s), step / floor = {:.2} (median of pairs), peak memory {:.1} MiB\n",
            1.0 / self.step,
            self.dt / self.step,
            self.dt,
            self.step_over_floor,
            self.peak_memory as f64 / (1024.0 * 1024.0)
        );
        let st = &self.stokes;
        if st.stages.is_empty() {
            return out;
        }
        out += &format!(
            "bench: the same scene in creeping flow (fluid.model = stokes, ε = {:.4} cm), {} points, {} thread(s)\n",
            st.blob, o.points, o.threads
        );
        for (name, t) in &st.stages {
            out += &format!(
                "  {name:<20} {:>9.3} ms  {:>5.1} %\n",
                ms(*t),
                100.0 * t / st.step
            );
        }
        out += &format!(
            "  {:<20} {:>9.3} ms  ({:.0}× cheaper than the {}³ step; dt = {:.3e} s, its auto step)\n",
            "step",
            ms(st.step),
            self.step / st.step,
            o.grid,
            st.dt
        );
        out += &format!(
            "  the pair sums cost M²: as cheap as the {}³ step at M ≈ {:.0} points\n",
            o.grid,
            self.stokes_break_even(o.points)
        );
        out
    }

    /// The number of points at which the creeping-flow step, whose pair
    /// sums cost `M²`, would cost as much as the immersed boundary step
    /// (whose cost hardly depends on `M`): `M √(t_IB / t_Stokes)`.
    pub fn stokes_break_even(&self, points: usize) -> f64 {
        points as f64 * (self.step / self.stokes.step).sqrt()
    }

    /// The same as a record (`ibrod bench --json`), times in ms.
    pub fn record(&self) -> BenchRecord {
        let o = &self.options;
        BenchRecord {
            scheme: o.scheme,
            sets: o.sets.clone(),
            grid: o.grid,
            points: o.points,
            threads: o.threads,
            steps: o.steps,
            step_ms: self.step * 1e3,
            stages_ms: self
                .stages
                .iter()
                .map(|(n, t)| (n.to_string(), t * 1e3))
                .collect(),
            recording_ms: self.recording.map(|r| r * 1e3),
            live_step_ms: self.live.map(|l| l.with * 1e3),
            live_off_step_ms: self.live.map(|l| l.without * 1e3),
            fft_floor_ms: self.fft_floor * 1e3,
            fft_forward_ms: self.fft_single.0 * 1e3,
            fft_inverse_ms: self.fft_single.1 * 1e3,
            steps_per_second: 1.0 / self.step,
            sim_seconds_per_wall_second: self.dt / self.step,
            step_over_floor: self.step_over_floor,
            peak_memory_bytes: self.peak_memory,
            vector_kernels: Some(vector_kernels_name(self.vector_kernels).to_string()),
            stokes: (!self.stokes.stages.is_empty()).then(|| StokesBenchRecord {
                blob: self.stokes.blob,
                step_ms: self.stokes.step * 1e3,
                stages_ms: self
                    .stokes
                    .stages
                    .iter()
                    .map(|(n, t)| (n.to_string(), t * 1e3))
                    .collect(),
                dt: self.stokes.dt,
                ib_step_over_stokes_step: self.step / self.stokes.step,
                break_even_points: self.stokes_break_even(self.options.points),
            }),
        }
    }
}

/// A [`BenchReport`] as JSON: the options, the step and each stage in ms
/// (a stage by its name), the FFT floor and the rates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchRecord {
    /// Time-stepping scheme.
    pub scheme: Scheme,
    /// Overrides.
    pub sets: Vec<String>,
    /// Cells per side.
    pub grid: usize,
    /// Rod points.
    pub points: usize,
    /// Worker threads.
    pub threads: usize,
    /// Timed steps.
    pub steps: usize,
    /// Median step, ms.
    pub step_ms: f64,
    /// Median time of each stage, ms.
    pub stages_ms: BTreeMap<String, f64>,
    /// Recording's share of a step, ms.
    pub recording_ms: Option<f64>,
    /// The step streaming live to a connected receiver, ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub live_step_ms: Option<f64>,
    /// The same blocks' step without the stream, ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub live_off_step_ms: Option<f64>,
    /// The step's FFT floor, ms.
    pub fft_floor_ms: f64,
    /// One forward transform, ms.
    pub fft_forward_ms: f64,
    /// One inverse transform, ms.
    pub fft_inverse_ms: f64,
    /// Steps per wall second.
    pub steps_per_second: f64,
    /// Simulated seconds per wall second.
    pub sim_seconds_per_wall_second: f64,
    /// Step over its FFT floor (median of pairs).
    pub step_over_floor: f64,
    /// Peak resident memory, bytes.
    pub peak_memory_bytes: u64,
    /// The instruction set of the grid's vector kernels
    /// ([`crate::fluid::VectorKernels`]): `avx512f`, `avx2` or `portable`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vector_kernels: Option<String>,
    /// The same scene's step with the creeping-flow engine (not for
    /// `trapezoidal`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stokes: Option<StokesBenchRecord>,
}

/// [`StokesBench`] as JSON, times in ms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StokesBenchRecord {
    /// Blob `ε`, cm.
    pub blob: f64,
    /// Median step, ms.
    pub step_ms: f64,
    /// Median time of each stage the engine runs, ms.
    pub stages_ms: BTreeMap<String, f64>,
    /// Its time step, s.
    pub dt: f64,
    /// The immersed boundary step over the creeping-flow step.
    pub ib_step_over_stokes_step: f64,
    /// Points at which the two steps would cost the same.
    pub break_even_points: f64,
}

/// Times of the bare 3D transforms (`ibrod bench --fft-only`), s.
#[derive(Clone, Debug)]
pub struct FftTimes {
    /// Cells per side.
    pub grid: usize,
    /// Worker threads.
    pub threads: usize,
    /// One forward transform per repetition.
    pub forward: Vec<f64>,
    /// One inverse transform per repetition.
    pub inverse: Vec<f64>,
}

/// Times `reps` forward and inverse transforms of an `n³` grid, alternating,
/// after two warm-up pairs, in a pool of `threads` threads; the input is a
/// fixed pseudo-random field, refreshed (untimed) before each forward
/// transform since that transform destroys it.
pub fn fft_times(
    n: usize,
    threads: usize,
    reps: usize,
) -> Result<FftTimes, Box<dyn std::error::Error + Send + Sync>> {
    use crate::fluid::fft3::{RealFft3, C64};
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    Ok(pool.install(|| {
        let mut fft = RealFft3::new(n);
        // A 64-bit LCG: the same field in every run and process.
        let mut seed = 1u64;
        let field: Vec<f64> = (0..n * n * n)
            .map(|_| {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let mut real = field.clone();
        let mut spec = vec![C64::new(0.0, 0.0); fft.spectrum_len()];
        let (mut forward, mut inverse) = (Vec::with_capacity(reps), Vec::with_capacity(reps));
        for k in 0..reps + 2 {
            if crate::interrupt::requested() {
                break;
            }
            real.copy_from_slice(&field);
            let t0 = Instant::now();
            fft.forward(&mut real, &mut spec);
            let t1 = Instant::now();
            fft.inverse(&mut spec, &mut real);
            let t2 = Instant::now();
            if k >= 2 {
                forward.push((t1 - t0).as_secs_f64());
                inverse.push((t2 - t1).as_secs_f64());
            }
        }
        FftTimes {
            grid: n,
            threads,
            forward,
            inverse,
        }
    }))
}

impl FftTimes {
    fn min(v: &[f64]) -> f64 {
        v.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// One line for the terminal.
    pub fn text(&self) -> String {
        format!(
            "fft: {}³ real transforms, {} thread(s), {} repetitions: forward min {:.3} ms median {:.3} ms, inverse min {:.3} ms median {:.3} ms\n",
            self.grid,
            self.threads,
            self.forward.len(),
            Self::min(&self.forward) * 1e3,
            median(self.forward.clone()) * 1e3,
            Self::min(&self.inverse) * 1e3,
            median(self.inverse.clone()) * 1e3,
        )
    }

    /// The same as a record, with every sample (ms).
    pub fn record(&self) -> FftRecord {
        FftRecord {
            grid: self.grid,
            threads: self.threads,
            forward_min_ms: Self::min(&self.forward) * 1e3,
            forward_median_ms: median(self.forward.clone()) * 1e3,
            inverse_min_ms: Self::min(&self.inverse) * 1e3,
            inverse_median_ms: median(self.inverse.clone()) * 1e3,
            forward_ms: self.forward.iter().map(|t| t * 1e3).collect(),
            inverse_ms: self.inverse.iter().map(|t| t * 1e3).collect(),
        }
    }
}

/// [`FftTimes`] as JSON (`ibrod bench --fft-only --json`), ms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FftRecord {
    /// Cells per side.
    pub grid: usize,
    /// Worker threads.
    pub threads: usize,
    /// Fastest forward transform.
    pub forward_min_ms: f64,
    /// Median forward transform.
    pub forward_median_ms: f64,
    /// Fastest inverse transform.
    pub inverse_min_ms: f64,
    /// Median inverse transform.
    pub inverse_median_ms: f64,
    /// Every forward transform.
    pub forward_ms: Vec<f64>,
    /// Every inverse transform.
    pub inverse_ms: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The benchmark as `ibrod bench` runs it (64³, c = h, 40 steps, with
    /// recordings) finishes for each scheme with positive, finite figures:
    /// each scheme steps inside its own stability limit (neither euler nor
    /// trapezoidal can run the default 0.02 s at c = h on 64³).
    #[test]
    fn the_default_benchmark_runs_for_each_scheme() {
        for scheme in Scheme::ALL {
            let opts = BenchOptions {
                scheme,
                ..BenchOptions::default()
            };
            let r = bench(&opts).unwrap_or_else(|e| panic!("{}: {e}", scheme.name()));
            assert_eq!(r.dt, bench_step(scheme));
            let recording = r.recording.unwrap();
            for (name, v) in [
                ("step", r.step),
                ("step/floor", r.step_over_floor),
                ("recording", recording),
            ] {
                assert!(v.is_finite() && v > 0.0, "{}: {name} = {v}", scheme.name());
            }
        }
    }
}
