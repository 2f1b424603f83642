//! A run watched as it computes: `ibrod run --connect`, `--serve-web`,
//! `--stdout` and `--spawn` against receivers this test starts on
//! 127.0.0.1 (the SDK's own gRPC server and client, in this process).
//! What arrives is written to an `.rrd` and read back by the crate's own
//! reader beside the run's file. Nothing here reaches beyond 127.0.0.1.

use crate::common;

use ibrod::playback::{read_blueprint, read_recording, Recording};
use re_log_channel::{DataSourceMessage, LogReceiver};
use rerun::external::re_grpc_server::{self, shutdown, MemoryLimit, ServerOptions};
use rerun::external::re_uri::{ProxyUri, RedapUri};
use rerun::log::{Chunk, LogMsg};
use rerun::sink::{FileSink, LogSink};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A port on 127.0.0.1 that was free a moment ago.
fn free_port() -> u16 {
    TcpListener::bind(("127.0.0.1", 0))
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("a tokio runtime")
}

/// Everything `rx` delivers, kept in order by a thread of its own.
fn keep(rx: LogReceiver) -> Arc<Mutex<Vec<LogMsg>>> {
    let msgs = Arc::new(Mutex::new(Vec::new()));
    let kept = msgs.clone();
    std::thread::spawn(move || {
        while let Ok(m) = rx.recv() {
            if let Some(DataSourceMessage::LogMsg(msg)) = m.data() {
                kept.lock().unwrap().push(msg.clone());
            }
        }
    });
    msgs
}

/// What a viewer is to a live run: the SDK's gRPC server on 127.0.0.1,
/// keeping every message written to it.
struct Receiver {
    rt: Option<tokio::runtime::Runtime>,
    /// The server runs until this is dropped or stopped.
    _signal: shutdown::Signal,
    port: u16,
    msgs: Arc<Mutex<Vec<LogMsg>>>,
}

impl Receiver {
    fn start(port: u16) -> Receiver {
        let rt = runtime();
        let (signal, shutdown) = shutdown::shutdown();
        let options = ServerOptions {
            memory_limit: MemoryLimit::UNLIMITED,
            ..Default::default()
        };
        let rx = {
            let _in = rt.enter();
            let (rx, _handle) = re_grpc_server::spawn_with_recv(
                SocketAddr::from(([127, 0, 0, 1], port)),
                options,
                shutdown,
            );
            rx
        };
        let start = Instant::now();
        while TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "the receiver listens"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        Receiver {
            rt: Some(rt),
            _signal: signal,
            port,
            msgs: keep(rx),
        }
    }

    fn url(&self) -> String {
        format!("rerun+http://127.0.0.1:{}/proxy", self.port)
    }

    /// The receiver goes away as a killed viewer does: every connection
    /// drops at once.
    fn kill(&mut self) {
        if let Some(rt) = self.rt.take() {
            rt.shutdown_background();
        }
    }
}

/// Waits until `msgs` stops growing for `idle` (at most `limit`).
fn settle(msgs: &Mutex<Vec<LogMsg>>, idle: Duration, limit: Duration) {
    let start = Instant::now();
    let mut last = (usize::MAX, Instant::now());
    while start.elapsed() < limit {
        let n = msgs.lock().unwrap().len();
        if n != last.0 {
            last = (n, Instant::now());
        } else if last.1.elapsed() >= idle {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `msgs` written to `path` as Rerun writes a file, then read back.
fn saved(msgs: &[LogMsg], path: &Path) -> Recording {
    {
        let sink = FileSink::new(path).expect("a file sink");
        for m in msgs {
            sink.send(m.clone());
        }
        LogSink::flush_blocking(&sink, Duration::from_secs(30)).expect("flushed");
    }
    read_recording(path).expect("what arrived reads back as a recording")
}

/// The steps of the `rod/centerline` rows in the order they arrived.
fn centerline_steps(msgs: &[LogMsg]) -> Vec<i64> {
    let mut steps = Vec::new();
    for m in msgs {
        if let LogMsg::ArrowMsg(store, arrow) = m {
            if store.kind() != rerun::StoreKind::Recording {
                continue;
            }
            let chunk = Chunk::from_arrow_msg(arrow).expect("a chunk");
            if chunk.entity_path() != &rerun::EntityPath::from("rod/centerline")
                || chunk.is_static()
            {
                continue;
            }
            let step = chunk
                .timelines()
                .get(&rerun::TimelineName::from("step"))
                .expect("the step timeline");
            steps.extend_from_slice(step.times_raw());
        }
    }
    steps
}

fn small<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["run", "loop"];
    args.extend(common::SMALL);
    args.extend(extra);
    args
}

/// What arrived is the run: the same drawn frames and scalar rows as the
/// run's own file, the drawn frames in step order, and the blueprint.
fn assert_is_the_run(msgs: &[LogMsg], got: &Path, file: &Path) {
    let arrived = saved(msgs, got);
    let written = read_recording(file).expect("the run's file");
    assert!(!written.truncated && !arrived.truncated);
    let steps = |r: &Recording| r.geometry.iter().map(|f| f.step).collect::<Vec<_>>();
    assert!(written.geometry.len() >= 3, "{:?}", steps(&written));
    assert_eq!(
        steps(&arrived),
        steps(&written),
        "every drawn frame arrived"
    );
    assert_eq!(arrived.geometry, written.geometry, "as the file holds them");
    assert_eq!(arrived.scalars, written.scalars, "every scalar row arrived");
    assert_eq!(arrived.facts.scene_toml, written.facts.scene_toml);
    let order = centerline_steps(msgs);
    let expected: Vec<i64> = steps(&written).iter().map(|s| *s as i64).collect();
    assert_eq!(
        order, expected,
        "the frames arrived once each, in step order"
    );
    let bp = read_blueprint(got).expect("the blueprint arrived");
    assert!(bp.activated, "and was activated");
    assert!(
        bp.view("3D").is_some() && bp.view("TimeSeries").is_some(),
        "{:?}",
        bp.views
    );
    assert!(
        bp.view("3D").and_then(|v| v.eye).is_some(),
        "it frames the rod"
    );
}

#[test]
fn a_run_streams_every_frame_in_order_with_its_blueprint_and_its_file_beside() {
    let dir = common::tempdir();
    let d = dir.path();
    let receiver = Receiver::start(free_port());
    let url = receiver.url();
    let out = common::ibrod_ok(
        d,
        &small(&["--steps", "40", "--out", "run.rrd", "--connect", &url]),
    );
    // Besides the progress lines a run prints to a pipe.
    let err: String = String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter(|l| !l.starts_with("progress: "))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(
        err.trim_end(),
        format!("ibrod: streaming live to {url}"),
        "no warning"
    );
    // The summary says nothing of the stream: it names the files written.
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(summary.contains("wrote        run.rrd"), "{summary}");
    settle(
        &receiver.msgs,
        Duration::from_secs(1),
        Duration::from_secs(30),
    );
    let msgs = receiver.msgs.lock().unwrap().clone();
    assert_is_the_run(&msgs, &d.join("got.rrd"), &d.join("run.rrd"));
}

#[test]
fn a_resumed_run_streams_its_piece() {
    let dir = common::tempdir();
    let d = dir.path();
    common::ibrod_ok(
        d,
        &small(&[
            "--steps",
            "20",
            "--out",
            "a.rrd",
            "--checkpoint",
            "c.ckpt",
            "--quiet",
        ]),
    );
    let receiver = Receiver::start(free_port());
    let url = receiver.url();
    common::ibrod_ok(
        d,
        &[
            "run",
            "--resume",
            "c.ckpt",
            "--steps",
            "40",
            "--out",
            "b.rrd",
            "--connect",
            &url,
            "--quiet",
        ],
    );
    settle(
        &receiver.msgs,
        Duration::from_secs(1),
        Duration::from_secs(30),
    );
    let msgs = receiver.msgs.lock().unwrap().clone();
    assert_is_the_run(&msgs, &d.join("got.rrd"), &d.join("b.rrd"));
    let got = read_recording(&d.join("got.rrd")).unwrap();
    assert_eq!(
        got.geometry.first().map(|f| f.step),
        Some(20),
        "from the checkpoint on"
    );
    assert_eq!(got.geometry.last().map(|f| f.step), Some(40));
}

#[test]
fn a_viewer_killed_mid_run_leaves_the_run_and_its_files_complete() {
    let dir = common::tempdir();
    let d = dir.path();
    let mut receiver = Receiver::start(free_port());
    let url = receiver.url();
    let child = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(d)
        .args(small(&[
            "--until",
            "60",
            "--out",
            "run.rrd",
            "--out",
            "run.mcap",
            "--connect",
            &url,
            "--quiet",
        ]))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn ibrod");
    // Killed once the first drawn frames have arrived.
    let start = Instant::now();
    while centerline_steps(&receiver.msgs.lock().unwrap()).len() < 2 {
        assert!(start.elapsed() < Duration::from_secs(60), "frames arrive");
        std::thread::sleep(Duration::from_millis(10));
    }
    receiver.kill();
    let out = child.wait_with_output().expect("ibrod ends");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one warning: {err}");
    assert!(
        lines[0].starts_with(&format!("ibrod: the viewer at {url} went away (")),
        "{err}"
    );
    assert!(
        lines[0].ends_with("the run goes on without it, and its files complete"),
        "{err}"
    );
    for f in ["run.rrd", "run.mcap"] {
        let r = read_recording(&d.join(f)).expect("the file reads");
        assert!(!r.truncated, "{f} is complete");
        assert_eq!(
            r.geometry.last().map(|g| g.step),
            Some(3000),
            "{f} holds the whole run"
        );
        assert_eq!(r.run_error, None, "{f}");
    }
}

#[test]
fn stdout_carries_the_recording_and_the_summary_goes_to_stderr() {
    let dir = common::tempdir();
    let d = dir.path();
    let out = common::ibrod_ok(
        d,
        &small(&["--steps", "30", "--out", "run.rrd", "--stdout"]),
    );
    std::fs::write(d.join("piped.rrd"), &out.stdout).unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("wrote        run.rrd"),
        "the summary on stderr: {err}"
    );
    let piped = read_recording(&d.join("piped.rrd")).expect("stdout reads as a recording");
    let written = read_recording(&d.join("run.rrd")).unwrap();
    assert!(!piped.truncated);
    assert_eq!(piped.geometry, written.geometry);
    assert_eq!(piped.scalars, written.scalars);
    assert!(read_blueprint(&d.join("piped.rrd")).unwrap().activated);
    let shown = common::ibrod_ok(d, &["inspect", "piped.rrd"]);
    let text = String::from_utf8_lossy(&shown.stdout);
    assert!(text.contains("steps 0..30"), "{text}");
}

/// The response to `GET path` from 127.0.0.1:`port`: the status line and
/// the body's length.
fn get(port: u16, path: &str) -> (String, usize) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).expect("connect to the web viewer");
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut bytes = Vec::new();
    s.read_to_end(&mut bytes).expect("a response");
    let text = String::from_utf8_lossy(&bytes);
    let status = text.lines().next().unwrap_or_default().to_string();
    let body = bytes
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .map_or(0, |i| bytes.len() - i - 4);
    (status, body)
}

/// The next line of `ibrod`'s stderr that contains `what`.
fn line_with(lines: &mut impl Iterator<Item = std::io::Result<String>>, what: &str) -> String {
    for line in lines.by_ref() {
        let line = line.expect("stderr");
        if line.contains(what) {
            return line;
        }
    }
    panic!("no line with {what:?}");
}

fn sigint(child: &Child) {
    let ok = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill")
        .success();
    assert!(ok);
}

#[test]
fn serve_web_serves_the_viewer_and_the_whole_run_to_a_late_viewer_until_sigint() {
    let dir = common::tempdir();
    let d = dir.path();
    let (web, grpc) = (free_port(), free_port());
    let mut child = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(d)
        .args(small(&["--steps", "40", "--out", "run.rrd", "--serve-web"]))
        .args([
            "--web-port",
            &web.to_string(),
            "--grpc-port",
            &grpc.to_string(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn ibrod");
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let page = line_with(&mut lines, "live view at");
    let grpc_url = format!("rerun+http://127.0.0.1:{grpc}/proxy");
    assert_eq!(
        page,
        format!(
            "ibrod: live view at {} (Rerun's web viewer; gRPC at {grpc_url})",
            ibrod::record::live::viewer_page(&format!("http://127.0.0.1:{web}"), &grpc_url)
        )
    );
    let (status, body) = get(web, "/");
    assert!(status.starts_with("HTTP/1.1 200"), "{status}");
    assert!(body > 1000, "the page: {body} bytes");
    let (status, wasm) = get(web, "/re_viewer_bg.wasm");
    assert!(status.starts_with("HTTP/1.1 200"), "{status}");
    assert!(wasm > 10 << 20, "the viewer itself: {wasm} bytes");

    // A viewer that opens after the run has ended gets all of it.
    line_with(&mut lines, "the run has ended; serving it at");
    let rt = runtime();
    let RedapUri::Proxy(uri) = grpc_url.parse::<RedapUri>().unwrap() else {
        panic!("a proxy URL");
    };
    let uri: ProxyUri = uri;
    let handle = re_async::AsyncRuntimeHandle::new_native(rt.handle().clone());
    let msgs = keep(rerun::external::re_grpc_client::stream(&handle, uri));
    settle(&msgs, Duration::from_secs(2), Duration::from_secs(60));
    let got = msgs.lock().unwrap().clone();
    assert_is_the_run(&got, &d.join("got.rrd"), &d.join("run.rrd"));

    // Still serving, until Ctrl-C; then it exits 0 (the run was complete).
    assert!(child.try_wait().unwrap().is_none(), "still serving");
    assert_eq!(get(web, "/").0.split(' ').nth(1), Some("200"));
    sigint(&child);
    let status = child.wait().expect("ibrod ends");
    assert!(status.success(), "{status}");
    assert!(
        TcpStream::connect(("127.0.0.1", web)).is_err(),
        "the server stopped"
    );
}

#[test]
fn serve_for_ends_serving_by_itself() {
    let dir = common::tempdir();
    let start = Instant::now();
    let out = common::ibrod_ok(
        dir.path(),
        &small(&[
            "--steps",
            "5",
            "--serve-web",
            "--web-port",
            "0",
            "--grpc-port",
            "0",
            "--serve-for",
            "1",
            "--quiet",
        ]),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("for 1 s"), "{err}");
    assert!(start.elapsed() >= Duration::from_secs(1));
}

#[test]
fn spawn_starts_the_rerun_on_path_or_says_there_is_none() {
    let dir = common::tempdir();
    let d = dir.path();
    // No `rerun` on PATH: one line, exit 2, nothing run.
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let port = free_port();
    let out = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(d)
        .env("PATH", &empty)
        .args(small(&["--steps", "5", "--out", "run.rrd", "--spawn"]))
        .args(["--grpc-port", &port.to_string()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("ibrod: --spawn: no `rerun` viewer on PATH; install it with `pip install rerun-sdk==0.36.3`"),
        "{err}"
    );
    assert!(!d.join("run.rrd").exists(), "refused before the run");

    // A `rerun` on PATH is started with the port; the run streams to
    // whatever listens there once it does (here: this test's receiver).
    let bin = d.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let args_file = d.join("rerun-args");
    let script = format!(
        "#!/bin/sh\n[ \"$1\" = --version ] && exit 0\necho \"$@\" > {}\n",
        args_file.display()
    );
    std::fs::write(bin.join("rerun"), script).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(bin.join("rerun"), std::fs::Permissions::from_mode(0o755)).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(d)
        .env("PATH", &bin)
        .args(small(&[
            "--steps", "40", "--out", "run.rrd", "--spawn", "--quiet",
        ]))
        .args(["--grpc-port", &port.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !args_file.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "rerun was started"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let receiver = Receiver::start(port);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let args = std::fs::read_to_string(&args_file).unwrap();
    assert!(args.contains(&format!("--port={port}")), "{args}");
    settle(
        &receiver.msgs,
        Duration::from_secs(1),
        Duration::from_secs(30),
    );
    let msgs = receiver.msgs.lock().unwrap().clone();
    assert_is_the_run(&msgs, &d.join("got.rrd"), &d.join("run.rrd"));
}

#[test]
fn a_connect_without_a_viewer_warns_once_and_the_run_completes() {
    let dir = common::tempdir();
    let d = dir.path();
    let url = format!("rerun+http://127.0.0.1:{}/proxy", free_port());
    let start = Instant::now();
    let out = common::ibrod_ok(
        d,
        &small(&[
            "--steps",
            "20",
            "--out",
            "run.rrd",
            "--connect",
            &url,
            "--quiet",
        ]),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with(&format!("ibrod: the viewer at {url} does not answer yet")),
        "{err}"
    );
    // It waited for a viewer a bounded time at the end.
    assert!(start.elapsed() < Duration::from_secs(60));
    let r = read_recording(&d.join("run.rrd")).unwrap();
    assert_eq!(r.geometry.last().map(|g| g.step), Some(20));
}

#[test]
fn bad_live_flags_get_one_line_and_exit_2() {
    let dir = common::tempdir();
    let d = dir.path();
    let held = TcpListener::bind(("127.0.0.1", 0)).unwrap();
    let used = held.local_addr().unwrap().port().to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--connect", "loop"],
            "--connect loop: not a Rerun gRPC URL",
        ),
        (
            vec!["--serve-web", "--grpc-port", &used],
            "cannot listen on 127.0.0.1:",
        ),
        (
            vec!["--serve-web", "--web-port", &used, "--grpc-port", "0"],
            "--web-port",
        ),
        (
            vec!["--serve-web", "--server-memory-limit", "lots"],
            "--server-memory-limit lots:",
        ),
        (
            vec!["--serve-web", "--serve-for", "0"],
            "--serve-for 0: must be a positive",
        ),
        (vec!["--serve-for", "5"], "--serve-web"),
        (vec!["--connect", "--stdout"], "cannot be used with"),
        (
            vec!["--grpc-port", "9999"],
            "--grpc-port 9999: needs --serve-web or --spawn",
        ),
    ];
    for (flags, says) in cases {
        let mut args = small(&["--steps", "2", "--out", "x.rrd"]);
        args.extend(flags.iter().copied());
        let out = common::ibrod(d, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{flags:?}: {err}");
        assert!(err.contains(says), "{flags:?}: {err}");
        assert!(
            !d.join("x.rrd").exists(),
            "{flags:?}: refused before the run"
        );
    }
}
