//! `ibrod run`'s live view: the flags of Rerun's own tools (`--connect`,
//! `--serve-web`, `--stdout`, `--spawn`), parsed into a
//! [`LiveTarget`] and wired to [`LiveStream`].
use super::BadInput;
use anyhow::Result;
use clap::Args;
use ibrod::record::live::{
    LiveStream, LiveTarget, ServeOptions, DEFAULT_CONNECT_URL, DEFAULT_GRPC_PORT,
    DEFAULT_SERVER_MEMORY_LIMIT, DEFAULT_WEB_PORT, FINISH_WAIT,
};
use std::io::IsTerminal;
use std::net::IpAddr;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

#[derive(Args, Default, Clone, Debug)]
#[command(next_help_heading = "Live view (Rerun)")]
pub struct LiveArgs {
    /// Stream the run as it computes to a running Rerun viewer (`rerun`)
    /// at URL [default: rerun+http://127.0.0.1:9876/proxy].
    #[arg(
        long,
        value_name = "URL",
        num_args = 0..=1,
        default_missing_value = DEFAULT_CONNECT_URL,
        conflicts_with_all = ["serve_web", "stdout", "spawn"]
    )]
    pub connect: Option<String>,
    /// Host Rerun's web viewer and the gRPC server it reads the run from;
    /// prints the page to open, and keeps serving after the run until
    /// Ctrl-C (or --serve-for).
    #[arg(long, conflicts_with_all = ["stdout", "spawn"])]
    pub serve_web: bool,
    /// Write the .rrd stream to standard output (`| rerun -`); the summary
    /// goes to standard error.
    #[arg(long, conflicts_with = "spawn")]
    pub stdout: bool,
    /// Start the `rerun` viewer found on PATH and stream the run to it.
    #[arg(long)]
    pub spawn: bool,
    /// With --serve-web: the web viewer's HTTP port (0: a free one) [default: 9090].
    #[arg(long, value_name = "PORT", requires = "serve_web")]
    pub web_port: Option<u16>,
    /// With --serve-web: the gRPC server's port (0: a free one); with
    /// --spawn: the viewer's [default: 9876].
    #[arg(long, value_name = "PORT")]
    pub grpc_port: Option<u16>,
    /// With --serve-web: the address to listen on (0.0.0.0: every
    /// network interface) [default: 127.0.0.1].
    #[arg(long, value_name = "ADDR", requires = "serve_web")]
    pub bind: Option<IpAddr>,
    /// With --serve-web: the most the server keeps for a viewer that opens
    /// late, e.g. 1GiB or 25% (of the memory); past it the oldest frames go
    /// [default: 1GiB].
    #[arg(long, value_name = "SIZE", requires = "serve_web")]
    pub server_memory_limit: Option<String>,
    /// With --serve-web: keep serving this many seconds after the run ends
    /// (default: until Ctrl-C).
    #[arg(
        long,
        value_name = "SECONDS",
        requires = "serve_web",
        allow_negative_numbers = true
    )]
    pub serve_for: Option<f64>,
}

impl LiveArgs {
    /// The target the flags name, if any (checked: exit 2 on bad values).
    pub fn target(&self) -> Result<Option<LiveTarget>> {
        if let Some(port) = self.grpc_port {
            if !(self.serve_web || self.spawn) {
                return Err(
                    BadInput(format!("--grpc-port {port}: needs --serve-web or --spawn")).into(),
                );
            }
            if self.spawn && port == 0 {
                return Err(BadInput(
                    "--grpc-port 0: --spawn needs the port its viewer listens on".into(),
                )
                .into());
            }
        }
        if let Some(s) = self.serve_for {
            if !(s > 0.0 && s.is_finite()) {
                return Err(BadInput(format!(
                    "--serve-for {s}: must be a positive number of seconds"
                ))
                .into());
            }
        }
        let grpc_port = self.grpc_port.unwrap_or(DEFAULT_GRPC_PORT);
        Ok(if let Some(url) = &self.connect {
            Some(LiveTarget::Connect(url.clone()))
        } else if self.serve_web {
            Some(LiveTarget::Serve(ServeOptions {
                bind: self.bind.unwrap_or(IpAddr::from([127, 0, 0, 1])),
                grpc_port,
                web_port: Some(self.web_port.unwrap_or(DEFAULT_WEB_PORT)),
                memory_limit: self
                    .server_memory_limit
                    .clone()
                    .unwrap_or_else(|| DEFAULT_SERVER_MEMORY_LIMIT.to_string()),
            }))
        } else if self.stdout {
            if std::io::stdout().is_terminal() {
                return Err(BadInput(
                    "--stdout: standard output is a terminal; pipe it to a viewer \
                     (`ibrod run loop --stdout | rerun -`) or into a file"
                        .into(),
                )
                .into());
            }
            Some(LiveTarget::Stdout)
        } else if self.spawn {
            Some(LiveTarget::Spawn(grpc_port))
        } else {
            None
        })
    }

    /// Opens the live stream the flags name (none without them) and says
    /// where it goes on standard error (the page to open, always; the
    /// rest unless `quiet`).
    pub fn open(&self, quiet: bool) -> Result<Option<LiveStream>> {
        let Some(target) = self.target()? else {
            return Ok(None);
        };
        let stream = LiveStream::open(&target, |w| eprintln!("ibrod: {w}"))
            .map_err(|e| BadInput(e.to_string()))?;
        let at = stream.endpoints();
        match (&target, &at.web, &at.grpc) {
            (LiveTarget::Serve(_), Some(page), Some(grpc)) => {
                eprintln!("ibrod: live view at {page} (Rerun's web viewer; gRPC at {grpc})")
            }
            (_, _, Some(grpc)) if !quiet => eprintln!("ibrod: streaming live to {grpc}"),
            _ => {}
        }
        Ok(Some(stream))
    }

    /// After the run: `--serve-web` keeps serving until Ctrl-C (`stop`) or
    /// for `--serve-for` seconds, unless the run was stopped; then the
    /// stream is closed.
    pub fn finish(&self, stream: LiveStream, stop: &AtomicBool, stopped: bool) {
        if self.serve_web && !stopped {
            let page = stream.endpoints().web.clone().unwrap_or_default();
            match self.serve_for {
                Some(s) => eprintln!("ibrod: the run has ended; serving it at {page} for {s} s"),
                None => eprintln!(
                    "ibrod: the run has ended; serving it at {page} until Ctrl-C (SIGINT)"
                ),
            }
            stream.serve_until(stop, self.serve_for.map(Duration::from_secs_f64));
        }
        stream.close(FINISH_WAIT);
    }
}
