#!/usr/bin/env bash
# A screenshot of a recording in Rerun's own web viewer, on a headless machine.
#
#   bash assets/viewer/screenshot.sh RECORDING.rrd OUT.png [--wait SECONDS] [--max-wait SECONDS] [--size WxH]
#
# Serves RECORDING with `rerun RECORDING --serve-web` (the viewer and the gRPC
# proxy on free local ports) and captures the page with Debian's Chromium
# (`apt-get install -y chromium`) driven by puppeteer-core, on SwiftShader.
# The first run installs the rerun CLI (PyPI rerun-sdk, the version of the
# rerun crate) into target/viewer-venv and puppeteer-core into
# target/viewer-node; both are git-ignored. The page is captured once it has
# stopped changing (checked every 5 s after --wait, default 45 s, up to
# --max-wait, default 600 s): the viewer has then loaded the whole recording
# and shows its last frame. With `pngquant` on PATH (`apt-get install -y
# pngquant`) the PNG is then reduced to 256 colours, which keeps a
# 1600x900 capture of the viewer's shaded 3D view to about a quarter of its size.
set -euo pipefail

usage() {
  echo "usage: bash assets/viewer/screenshot.sh RECORDING.rrd OUT.png [--wait SECONDS] [--max-wait SECONDS] [--size WxH]" >&2
  exit 2
}
[ $# -ge 2 ] || usage
recording=$1
out=$2
shift 2
[ -f "$recording" ] || { echo "screenshot.sh: recording $recording: no such file" >&2; exit 2; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
rerun_version=0.36.3
venv=$root/target/viewer-venv
node_dir=$root/target/viewer-node
chromium=${CHROMIUM:-$(command -v chromium || command -v chromium-browser || true)}
[ -n "$chromium" ] || { echo "screenshot.sh: no chromium on PATH (apt-get install -y chromium, or set CHROMIUM)" >&2; exit 2; }

if [ ! -x "$venv/bin/rerun" ]; then
  echo "installing rerun-sdk==$rerun_version into $venv ..." >&2
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q "rerun-sdk==$rerun_version"
fi
if [ ! -d "$node_dir/node_modules/puppeteer-core" ]; then
  echo "installing puppeteer-core into $node_dir ..." >&2
  mkdir -p "$node_dir"
  (cd "$node_dir" && { [ -f package.json ] || npm init -y >/dev/null; } &&
    npm install --no-audit --no-fund --silent puppeteer-core)
fi

free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
web_port=$(free_port)
grpc_port=$(free_port)
log=$(mktemp)
# The viewer's settings and analytics state stay in target/, not in $HOME.
# The server runs in its own process group (the `rerun` entry point starts
# the CLI binary as a child), which the exit trap ends as a whole.
XDG_CONFIG_HOME=$root/target/viewer-config XDG_DATA_HOME=$root/target/viewer-config \
  setsid "$venv/bin/rerun" "$recording" --serve-web --bind 127.0.0.1 \
  --web-viewer-port "$web_port" --port "$grpc_port" >"$log" 2>&1 &
server=$!
trap 'kill -- -"$server" 2>/dev/null || true; wait "$server" 2>/dev/null || true; rm -f "$log"' EXIT
for _ in $(seq 1 100); do
  if grep -q "Hosting a web-viewer" "$log"; then break; fi
  kill -0 "$server" 2>/dev/null || { cat "$log" >&2; exit 1; }
  sleep 0.1
done
url="http://127.0.0.1:$web_port/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A$grpc_port%2Fproxy"
mkdir -p "$(dirname "$out")"
NODE_PATH=$node_dir/node_modules node "$root/assets/viewer/screenshot.js" "$url" "$out" --chromium "$chromium" "$@"
if command -v pngquant >/dev/null; then
  pngquant --force --skip-if-larger --strip --quality 70-95 --output "$out" -- "$out" ||
    echo "screenshot.sh: pngquant left $out as captured" >&2
fi
ls -l "$out" >&2
