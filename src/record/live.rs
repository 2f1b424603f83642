//! Live output: a run's Rerun stream sent to a viewer as it is computed
//! (`ibrod run --connect`, `--serve-web`, `--stdout`, `--spawn`), the way
//! Rerun's own tools do it (`rerun::clap::RerunArgs`).
//!
//! A live recorder logs exactly what the file recorder logs
//! ([`super::rrd::RerunRecorder::live`]): every frame, every scalar and the
//! blueprint. Its recording stream's sink only queues what it is given and
//! returns; one thread of this module's own hands the queue to the SDK's
//! sink (a gRPC client, the SDK's gRPC server, or standard output). So the
//! step's thread never waits for the network or for a viewer:
//!
//! - before a viewer answers `--connect`, the stream waits in the queue
//!   (a viewer started later gets it from the start);
//! - a viewer that goes away (or a closed standard output) gives one
//!   warning, and the stream is dropped from then on;
//! - a viewer that does not keep up lets the queue grow to
//!   [`QUEUE_LIMIT_BYTES`]; beyond it, live messages are dropped (one
//!   warning).
//!
//! Nothing of the live output can fail the run ([`LiveRecorder`] turns its
//! errors into one warning): the files of the run complete either way.

use super::facts::RunFacts;
use super::sink::{Frame, Recorder, RunEnd};
use crate::error::{LiveError, RecordError};
use rerun::log::{ChunkBatcherConfig, LogMsg};
use rerun::sink::{FileSink, GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};
use rerun::{RecordingStream, RecordingStreamBuilder, RecordingStreamResult, SizeBytes};
use std::collections::VecDeque;
use std::net::IpAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The URL `--connect` uses without one: a Rerun viewer on this machine
/// (`rerun` listens there by default).
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";
/// Rerun's gRPC port (`--grpc-port`).
pub const DEFAULT_GRPC_PORT: u16 = 9876;
/// Rerun's web viewer port (`--web-port`).
pub const DEFAULT_WEB_PORT: u16 = 9090;
/// The most the gRPC server of `--serve-web` keeps for viewers that open
/// late (`--server-memory-limit`; Rerun's own default for `rerun
/// --serve-web`). Past it the oldest frames go; the static entities and
/// the blueprint are kept.
pub const DEFAULT_SERVER_MEMORY_LIMIT: &str = "1GiB";
/// The most the live queue holds for a viewer that is slow or not there
/// yet, bytes; past it live messages are dropped.
pub const QUEUE_LIMIT_BYTES: u64 = 256 * 1024 * 1024;
/// How long the end of a run waits for a viewer to receive the stream.
pub const FINISH_WAIT: Duration = Duration::from_secs(10);
/// How long `--connect` waits for a viewer before saying none answers
/// (the SDK's own wait on a flush).
pub const ANSWER_WAIT: Duration = Duration::from_secs(5);
/// How often the sending thread looks at its receiver.
const POLL: Duration = Duration::from_millis(50);

/// Where a live stream goes.
#[derive(Clone, Debug, PartialEq)]
pub enum LiveTarget {
    /// A Rerun viewer (or any Rerun gRPC server) listening at a
    /// `rerun+http://HOST:PORT/proxy` URL.
    Connect(String),
    /// Host the gRPC server (and Rerun's web viewer) that viewers connect to.
    Serve(ServeOptions),
    /// The `.rrd` stream on standard output (`| rerun -`).
    Stdout,
    /// Start the `rerun` viewer found on PATH, listening on this port, and
    /// connect to it (a viewer already listening there is used instead).
    Spawn(u16),
}

/// What `--serve-web` hosts.
#[derive(Clone, Debug, PartialEq)]
pub struct ServeOptions {
    /// The address both servers listen on.
    pub bind: IpAddr,
    /// The gRPC port (0: a free one).
    pub grpc_port: u16,
    /// The web viewer's HTTP port (0: a free one); `None`: no web viewer.
    pub web_port: Option<u16>,
    /// The server's memory limit in Rerun's words (`1GiB`, `25%`).
    pub memory_limit: String,
}

/// What was opened for the user to see.
#[derive(Clone, Debug, PartialEq)]
pub struct Endpoints {
    /// The gRPC URL a viewer connects to, or the one streamed to.
    pub grpc: Option<String>,
    /// The web viewer's page, connected to the stream (`--serve-web`).
    pub web: Option<String>,
}

/// The SDK's sink the sending thread feeds.
enum Inner {
    Client(GrpcSink),
    Server(rerun::grpc_server::GrpcServerSink),
    Stdout(FileSink),
}

/// Whether the receiver takes messages now.
enum Health {
    Ready,
    /// Not connected yet (a `--connect` viewer that has not answered).
    Waiting,
    /// Gone for good, and why.
    Gone(String),
}

impl Inner {
    fn sink(&self) -> &dyn LogSink {
        match self {
            Inner::Client(s) => s,
            Inner::Server(s) => s,
            Inner::Stdout(s) => s,
        }
    }

    fn batcher(&self) -> ChunkBatcherConfig {
        self.sink().default_batcher_config()
    }

    /// A look that does not wait (standard output is probed with a flush
    /// bounded by [`POLL`]).
    fn health(&self, probe: bool) -> Health {
        match self {
            Inner::Client(s) => match s.status() {
                GrpcSinkConnectionState::Connecting { .. } => Health::Waiting,
                GrpcSinkConnectionState::Connected => Health::Ready,
                GrpcSinkConnectionState::Disconnected(Ok(())) => {
                    Health::Gone("it closed the connection".into())
                }
                GrpcSinkConnectionState::Disconnected(Err(e)) => {
                    Health::Gone(lower_first(&e.to_string()))
                }
            },
            Inner::Server(_) => Health::Ready,
            Inner::Stdout(s) if probe => match LogSink::flush_blocking(s, POLL) {
                Err(SinkFlushError::Failed { .. }) => Health::Gone("the pipe was closed".into()),
                _ => Health::Ready,
            },
            Inner::Stdout(_) => Health::Ready,
        }
    }
}

enum Cmd {
    Msg(LogMsg, u64),
    /// Answer `true` once everything before it was handed on and flushed.
    Drain(Sender<bool>),
}

/// What the recorders, the sending thread and the owner share.
struct Shared {
    /// The receiver in words ("the viewer at URL", "standard output").
    name: String,
    batcher: ChunkBatcherConfig,
    /// The owner's sender; recorders clone it. `None` once closed.
    tx: Mutex<Option<Sender<Cmd>>>,
    queued: AtomicU64,
    dropped: AtomicU64,
    gone: AtomicBool,
    warned_full: AtomicBool,
    warned_quiet: AtomicBool,
    warned_gone: AtomicBool,
    warned_failed: AtomicBool,
    warn: Box<dyn Fn(&str) + Send + Sync>,
}

impl Shared {
    fn warn_once(&self, flag: &AtomicBool, text: &str) {
        if !flag.swap(true, Ordering::Relaxed) {
            (self.warn)(text);
        }
    }

    fn offer(&self, tx: &Sender<Cmd>, msg: LogMsg) {
        if self.gone.load(Ordering::Relaxed) {
            return;
        }
        let size = msg.total_size_bytes();
        let queued = self.queued.load(Ordering::Relaxed);
        if queued + size > QUEUE_LIMIT_BYTES {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            self.warn_once(
                &self.warned_full,
                &format!(
                    "{} does not keep up: {} MiB of the live stream are waiting, and what comes \
                     next is dropped until it catches up (the run and its files go on)",
                    self.name,
                    QUEUE_LIMIT_BYTES >> 20
                ),
            );
            return;
        }
        self.queued.fetch_add(size, Ordering::Relaxed);
        if tx.send(Cmd::Msg(msg, size)).is_err() {
            self.queued.fetch_sub(size, Ordering::Relaxed);
        }
    }
}

/// The sink of a live recorder's recording stream: it queues and returns.
struct QueueSink {
    shared: Arc<Shared>,
    tx: Sender<Cmd>,
}

impl LogSink for QueueSink {
    fn send(&self, msg: LogMsg) {
        self.shared.offer(&self.tx, msg);
    }

    /// Returns at once: the SDK flushes its sink from the recorder's
    /// `flush` (on the step's thread, every second); the wait for the
    /// viewer is [`LiveStream::close`]'s, after the run.
    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        Ok(())
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        self.shared.batcher
    }
}

/// The sending thread: hands the queue to the SDK's sink while the
/// receiver takes it, holds it while a `--connect` viewer has not
/// answered, and drops it once the receiver is gone.
fn forward(inner: Inner, rx: Receiver<Cmd>, shared: Arc<Shared>, done: Sender<()>) {
    let started = Instant::now();
    let mut pending: VecDeque<(LogMsg, u64)> = VecDeque::new();
    let mut drains: Vec<Sender<bool>> = Vec::new();
    let mut open = true;
    let mut closed: Option<Instant> = None;
    let mut probed = Instant::now();
    while open || !pending.is_empty() {
        match rx.recv_timeout(POLL) {
            Ok(cmd) => {
                let mut next = Some(cmd);
                while let Some(cmd) = next.take() {
                    match cmd {
                        Cmd::Msg(m, size) => pending.push_back((m, size)),
                        Cmd::Drain(reply) => drains.push(reply),
                    }
                    next = rx.try_recv().ok();
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                open = false;
                closed.get_or_insert_with(Instant::now);
            }
        }
        let probe = probed.elapsed() >= Duration::from_secs(1);
        if probe {
            probed = Instant::now();
        }
        match inner.health(probe) {
            Health::Ready => {
                while let Some((m, size)) = pending.pop_front() {
                    inner.sink().send(m);
                    shared.queued.fetch_sub(size, Ordering::Relaxed);
                }
                if !drains.is_empty() {
                    let ok = inner.sink().flush_blocking(FINISH_WAIT).is_ok();
                    for reply in drains.drain(..) {
                        let _ = reply.send(ok);
                    }
                }
            }
            Health::Waiting => {
                if started.elapsed() >= ANSWER_WAIT {
                    shared.warn_once(
                        &shared.warned_quiet,
                        &format!(
                            "{} does not answer yet: the run goes on, and the live stream \
                             waits for it until {} s after the run's end (start the viewer \
                             with `rerun`)",
                            shared.name,
                            FINISH_WAIT.as_secs()
                        ),
                    );
                }
                if closed.is_some_and(|t| t.elapsed() >= FINISH_WAIT) {
                    break;
                }
            }
            Health::Gone(why) => {
                if !shared.gone.swap(true, Ordering::Relaxed) {
                    shared.warn_once(
                        &shared.warned_gone,
                        &format!(
                            "{} went away ({why}); the run goes on without it, and its files \
                             complete",
                            shared.name
                        ),
                    );
                }
                for (_, size) in pending.drain(..) {
                    shared.queued.fetch_sub(size, Ordering::Relaxed);
                }
                for reply in drains.drain(..) {
                    let _ = reply.send(false);
                }
            }
        }
    }
    // Dropping the sink closes it: the client flushes what it holds, the
    // server stops, standard output gets the recording's footer.
    drop(inner);
    let _ = done.send(());
}

/// A live stream, open: its servers and its sending thread. Closed (and
/// its servers stopped) by [`LiveStream::close`] or when dropped.
pub struct LiveStream {
    shared: Arc<Shared>,
    endpoints: Endpoints,
    done: Option<Receiver<()>>,
    /// The web viewer's HTTP server, kept alive while the stream is open.
    web: Option<Box<dyn std::any::Any + Send>>,
}

/// What a run's options carry to make live recorders: a handle on an open
/// [`LiveStream`].
#[derive(Clone)]
pub struct LiveLink {
    shared: Arc<Shared>,
}

impl std::fmt::Debug for LiveLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveLink")
            .field("to", &self.shared.name)
            .finish()
    }
}

fn live_err(flag: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> LiveError {
    LiveError {
        flag: flag.to_string(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// A `rerun+http://HOST:PORT/proxy` URL, checked.
fn proxy_uri(flag: &str, url: &str) -> Result<rerun::external::re_uri::ProxyUri, LiveError> {
    let bad = |why: String| {
        live_err(
            flag,
            url,
            format!("not a Rerun gRPC URL ({why}); expected rerun+http://HOST:PORT/proxy"),
        )
    };
    match url.parse::<rerun::external::re_uri::RedapUri>() {
        Ok(rerun::external::re_uri::RedapUri::Proxy(uri)) => Ok(uri),
        Ok(_) => Err(bad("its path is not /proxy".into())),
        Err(e) => Err(bad(crate::output::text_in_words(&e.to_string()))),
    }
}

/// A port on `bind` that can be listened on: `port`, or a free one for 0.
fn free_port(flag: &str, bind: IpAddr, port: u16) -> Result<u16, LiveError> {
    let listener = std::net::TcpListener::bind((bind, port)).map_err(|e| {
        live_err(
            flag,
            port,
            format!(
                "cannot listen on {bind}:{port}: {} (choose another port; 0 picks a free one)",
                crate::output::plain(&e).to_lowercase()
            ),
        )
    })?;
    Ok(listener.local_addr().map(|a| a.port()).unwrap_or(port))
}

fn host(ip: IpAddr) -> String {
    match ip {
        // Through an SSH tunnel, and on the machine itself, the servers
        // are at the local address.
        ip if ip.is_unspecified() || ip.is_loopback() => "127.0.0.1".to_string(),
        IpAddr::V6(v6) => format!("[{v6}]"),
        IpAddr::V4(v4) => v4.to_string(),
    }
}

/// The web viewer's page that connects to `grpc` (Rerun's `?url=` form).
pub fn viewer_page(web_root: &str, grpc: &str) -> String {
    let mut q = String::new();
    for b in grpc.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            q.push(b as char);
        } else {
            q += &format!("%{b:02X}");
        }
    }
    format!("{}/?url={q}", web_root.trim_end_matches('/'))
}

impl LiveStream {
    /// Opens `target`: connects, binds the servers or starts the viewer.
    /// Warnings while the stream runs (a viewer that went away, ...) are
    /// given to `warn`, one line each, each at most once. An error is the
    /// user's: a bad URL, a port in use, no `rerun` on PATH.
    pub fn open(
        target: &LiveTarget,
        warn: impl Fn(&str) + Send + Sync + 'static,
    ) -> Result<LiveStream, LiveError> {
        let mut web = None;
        let (inner, name, endpoints) = match target {
            LiveTarget::Connect(url) => {
                let uri = proxy_uri("--connect", url)?;
                (
                    Inner::Client(GrpcSink::new(uri)),
                    format!("the viewer at {url}"),
                    Endpoints {
                        grpc: Some(url.clone()),
                        web: None,
                    },
                )
            }
            LiveTarget::Spawn(port) => {
                let opts = rerun::SpawnOptions {
                    port: *port,
                    ..Default::default()
                };
                let info = rerun::spawn(&opts).map_err(|e| match e {
                    rerun::SpawnError::ExecutableNotFoundInPath { .. } => live_err(
                        "--spawn",
                        "",
                        format!(
                            "no `rerun` viewer on PATH; install it with `pip install \
                             rerun-sdk=={}`, or use --serve-web",
                            rerun_version()
                        ),
                    ),
                    e => live_err("--spawn", "", crate::output::text_in_words(&e.to_string())),
                })?;
                let url = format!("rerun+http://127.0.0.1:{}/proxy", info.port);
                let uri = proxy_uri("--spawn", &url)?;
                (
                    Inner::Client(GrpcSink::new(uri)),
                    format!("the viewer at {url}"),
                    Endpoints {
                        grpc: Some(url),
                        web: None,
                    },
                )
            }
            LiveTarget::Stdout => {
                let sink = FileSink::stdout().map_err(|e| {
                    live_err("--stdout", "", crate::output::text_in_words(&e.to_string()))
                })?;
                (
                    Inner::Stdout(sink),
                    "standard output".to_string(),
                    Endpoints {
                        grpc: None,
                        web: None,
                    },
                )
            }
            LiveTarget::Serve(o) => {
                let memory_limit = rerun::MemoryLimit::parse(&o.memory_limit).map_err(|e| {
                    live_err(
                        "--server-memory-limit",
                        &o.memory_limit,
                        format!("{e} (e.g. 1GiB, 500MB or 25%)"),
                    )
                })?;
                let grpc_port = free_port("--grpc-port", o.bind, o.grpc_port)?;
                let grpc = format!("rerun+http://{}:{grpc_port}/proxy", host(o.bind));
                let page = match o.web_port {
                    Some(port) => {
                        if port != 0 && port == grpc_port {
                            return Err(live_err(
                                "--web-port",
                                port,
                                "is the gRPC port (--grpc-port); choose another",
                            ));
                        }
                        let server = rerun::serve_web_viewer(rerun::web_viewer::WebViewerConfig {
                            bind_ip: o.bind.to_string(),
                            web_port: port.into(),
                            connect_to: vec![grpc.clone()],
                            open_browser: false,
                            ..Default::default()
                        })
                        .map_err(|e| {
                            live_err(
                                "--web-port",
                                port,
                                crate::output::text_in_words(&e.to_string()),
                            )
                        })?;
                        let root = server.server_url();
                        let root = match o.bind {
                            b if b.is_unspecified() || b.is_loopback() => {
                                let port = root.rsplit(':').next().unwrap_or_default();
                                format!("http://127.0.0.1:{port}")
                            }
                            _ => root,
                        };
                        web = Some(Box::new(server) as Box<dyn std::any::Any + Send>);
                        Some(viewer_page(&root, &grpc))
                    }
                    None => None,
                };
                let sink = rerun::grpc_server::GrpcServerSink::new(
                    &o.bind.to_string(),
                    grpc_port,
                    rerun::ServerOptions {
                        memory_limit,
                        ..Default::default()
                    },
                )
                .map_err(|e| live_err("--bind", o.bind, e.to_string()))?;
                (
                    Inner::Server(sink),
                    format!("the server at {grpc}"),
                    Endpoints {
                        grpc: Some(grpc),
                        web: page,
                    },
                )
            }
        };
        let (tx, rx) = mpsc::channel();
        let shared = Arc::new(Shared {
            name,
            batcher: inner.batcher(),
            tx: Mutex::new(Some(tx)),
            queued: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            gone: AtomicBool::new(false),
            warned_full: AtomicBool::new(false),
            warned_quiet: AtomicBool::new(false),
            warned_gone: AtomicBool::new(false),
            warned_failed: AtomicBool::new(false),
            warn: Box::new(warn),
        });
        let (done_tx, done) = mpsc::channel();
        let thread_shared = shared.clone();
        std::thread::Builder::new()
            .name("ibrod-live".into())
            .spawn(move || forward(inner, rx, thread_shared, done_tx))
            .map_err(|e| live_err("live output", "", crate::output::plain(&e)))?;
        Ok(LiveStream {
            shared,
            endpoints,
            done: Some(done),
            web,
        })
    }

    /// Where the stream goes, for the user.
    pub fn endpoints(&self) -> &Endpoints {
        &self.endpoints
    }

    /// The handle a run's options carry ([`crate::run::RunOptions::live`]).
    pub fn link(&self) -> LiveLink {
        LiveLink {
            shared: self.shared.clone(),
        }
    }

    /// Messages dropped so far because the receiver did not keep up.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Waits (the servers still serving) until `stop` is set or `limit`
    /// has passed, whichever is first; without either, until `stop`.
    pub fn serve_until(&self, stop: &AtomicBool, limit: Option<Duration>) {
        let start = Instant::now();
        while !stop.load(Ordering::Relaxed) && limit.is_none_or(|l| start.elapsed() < l) {
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Closes the stream: what is queued goes on to the receiver for at
    /// most `wait` (a viewer that has not answered is waited for
    /// [`FINISH_WAIT`]), then the servers stop.
    pub fn close(mut self, wait: Duration) {
        self.shut(wait);
    }

    fn shut(&mut self, wait: Duration) {
        if let Ok(mut tx) = self.shared.tx.lock() {
            tx.take();
        }
        if let Some(done) = self.done.take() {
            // The sending thread gives up on a viewer that never answered
            // `FINISH_WAIT` after the end; one that is slow is left behind.
            if done.recv_timeout(wait + 4 * POLL).is_err() {
                let shared = &self.shared;
                shared.warn_once(
                    &shared.warned_quiet,
                    &format!(
                        "{} had not received the whole run {} s after its end; the rest of \
                         the live stream is dropped (the run's files are complete)",
                        shared.name,
                        wait.as_secs()
                    ),
                );
            }
        }
        self.web.take();
    }
}

impl Drop for LiveStream {
    fn drop(&mut self) {
        self.shut(FINISH_WAIT);
    }
}

impl LiveLink {
    /// The receiver in words ("the viewer at URL"), the name of a live
    /// recorder in its messages.
    pub fn name(&self) -> &str {
        &self.shared.name
    }

    /// A recording stream of `builder`'s recording into this live stream.
    pub fn stream(
        &self,
        builder: RecordingStreamBuilder,
    ) -> RecordingStreamResult<RecordingStream> {
        let tx = self
            .shared
            .tx
            .lock()
            .ok()
            .and_then(|t| t.clone())
            .unwrap_or_else(|| mpsc::channel().0);
        let (_enabled, info, properties, batcher, hooks, _blueprint) = builder.into_args();
        RecordingStream::new(
            info,
            properties,
            batcher,
            hooks,
            Box::new(QueueSink {
                shared: self.shared.clone(),
                tx,
            }),
        )
    }

    /// Waits at most `wait` for the receiver to have everything queued so
    /// far; `true` if it has.
    pub fn drain(&self, wait: Duration) -> bool {
        let Some(tx) = self.shared.tx.lock().ok().and_then(|t| t.clone()) else {
            return false;
        };
        let (reply, answer) = mpsc::channel();
        if tx.send(Cmd::Drain(reply)).is_err() {
            return false;
        }
        answer.recv_timeout(wait).unwrap_or(false)
    }

    /// Whether the receiver went away.
    pub fn gone(&self) -> bool {
        self.shared.gone.load(Ordering::Relaxed)
    }
}

/// The version of the Rerun SDK built in (the viewer to install).
pub fn rerun_version() -> String {
    rerun::external::re_build_info::CrateVersion::LOCAL.to_string()
}

/// `text` with its first letter in lower case (the SDK's messages are
/// sentences; here they follow a colon).
fn lower_first(text: &str) -> String {
    let mut c = text.chars();
    match c.next() {
        Some(f) => f.to_lowercase().chain(c).collect(),
        None => String::new(),
    }
}

/// A live recorder: a Rerun recorder into a [`LiveStream`] whose errors
/// never stop the run. Its first error is said once (through the stream's
/// warnings) and it records nothing more.
pub struct LiveRecorder {
    inner: Box<dyn Recorder>,
    link: LiveLink,
    failed: bool,
}

impl LiveRecorder {
    /// `inner` (a Rerun recorder into `link`'s stream), made tolerant.
    pub fn new(inner: Box<dyn Recorder>, link: LiveLink) -> Self {
        LiveRecorder {
            inner,
            link,
            failed: false,
        }
    }

    fn tolerate(&mut self, r: Result<(), RecordError>) -> Result<(), RecordError> {
        if let Err(e) = r {
            self.failed = true;
            let shared = &self.link.shared;
            shared.warn_once(
                &shared.warned_failed,
                &format!("live output stopped: {e}; the run goes on, and its files complete"),
            );
        }
        Ok(())
    }
}

impl Recorder for LiveRecorder {
    fn begin(&mut self, info: &RunFacts) -> Result<(), RecordError> {
        let r = self.inner.begin(info);
        self.tolerate(r)
    }

    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        if self.failed || self.link.gone() {
            return Ok(());
        }
        let r = self.inner.record(frame);
        self.tolerate(r)
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        if self.failed {
            return Ok(());
        }
        let r = self.inner.flush();
        self.tolerate(r)
    }

    /// Finishes the recording into the queue without waiting for the
    /// receiver ([`LiveStream::close`] does, after the run).
    fn finish(&mut self, end: &RunEnd) -> Result<(), RecordError> {
        let r = self.inner.finish(end);
        self.tolerate(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_viewer_page_carries_the_grpc_url_encoded() {
        assert_eq!(
            viewer_page("http://127.0.0.1:9090", "rerun+http://127.0.0.1:9876/proxy"),
            "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy"
        );
    }

    #[test]
    fn a_url_that_is_not_a_proxy_is_refused_in_words() {
        let e = proxy_uri("--connect", "loop").unwrap_err().to_string();
        assert!(e.starts_with("--connect loop: not a Rerun gRPC URL"), "{e}");
        assert!(proxy_uri("--connect", DEFAULT_CONNECT_URL).is_ok());
        let e = proxy_uri("--connect", "rerun+http://127.0.0.1:9876/catalog")
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected rerun+http://HOST:PORT/proxy"), "{e}");
    }

    #[test]
    fn a_port_in_use_is_refused_and_zero_picks_a_free_one() {
        let held = std::net::TcpListener::bind(("127.0.0.1", 0)).unwrap();
        let port = held.local_addr().unwrap().port();
        let e = free_port("--grpc-port", "127.0.0.1".parse().unwrap(), port)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!(
                "--grpc-port {port}: cannot listen on 127.0.0.1:{port}"
            )),
            "{e}"
        );
        let free = free_port("--grpc-port", "127.0.0.1".parse().unwrap(), 0).unwrap();
        assert_ne!(free, 0);
    }
}
