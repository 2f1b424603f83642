#!/usr/bin/env bash
# A screenshot of a run watched live in Rerun's web viewer, taken while the
# run computes, on a headless machine.
#
#   bash assets/viewer/live.sh OUT.png [--at SECONDS] [--size WxH] [-- RUN ARGS...]
#
# Starts `ibrod run loop --serve-web` (or `ibrod run RUN ARGS... --serve-web`)
# on free local ports, opens the page it prints in Debian's Chromium
# (`apt-get install -y chromium`) driven by puppeteer-core on SwiftShader,
# and captures it --at seconds (default 150) after the page has loaded,
# with the run still going: the viewer follows the newest frame as it
# arrives. The run is then stopped (SIGINT), and the script prints the
# step it had reached (its summary's `run` line). The ibrod binary is target/release/ibrod (IBROD=PATH
# overrides it; build it with `cargo build --release`). The first run
# installs puppeteer-core into target/viewer-node (git-ignored), as
# screenshot.sh does; with `pngquant` on PATH the PNG is reduced to 256
# colours.
set -euo pipefail

usage() {
  echo "usage: bash assets/viewer/live.sh OUT.png [--at SECONDS] [--size WxH] [-- RUN ARGS...]" >&2
  exit 2
}
[ $# -ge 1 ] || usage
out=$1
shift
at=150
size=1600x900
run_args=(loop)
while [ $# -gt 0 ]; do
  case $1 in
    --at) [ $# -ge 2 ] || usage; at=$2; shift 2 ;;
    --size) [ $# -ge 2 ] || usage; size=$2; shift 2 ;;
    --) shift; run_args=("$@"); break ;;
    *) usage ;;
  esac
done
[[ $at =~ ^[0-9]+$ ]] || { echo "live.sh: --at $at: expected whole seconds" >&2; exit 2; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
ibrod=${IBROD:-$root/target/release/ibrod}
[ -x "$ibrod" ] || { echo "live.sh: $ibrod: not built (cargo build --release)" >&2; exit 2; }
node_dir=$root/target/viewer-node
chromium=${CHROMIUM:-$(command -v chromium || command -v chromium-browser || true)}
[ -n "$chromium" ] || { echo "live.sh: no chromium on PATH (apt-get install -y chromium, or set CHROMIUM)" >&2; exit 2; }
if [ ! -d "$node_dir/node_modules/puppeteer-core" ]; then
  echo "installing puppeteer-core into $node_dir ..." >&2
  mkdir -p "$node_dir"
  (cd "$node_dir" && { [ -f package.json ] || npm init -y >/dev/null; } &&
    npm install --no-audit --no-fund --silent puppeteer-core)
fi

work=$(mktemp -d)
log=$work/run.log
mkdir -p "$(dirname "$out")"
# The run writes its recording into a scratch folder; it serves for up to an
# hour after its end, and is stopped (SIGINT) when the capture is taken.
(cd "$work" && exec setsid "$ibrod" run "${run_args[@]}" --out "$work/live.rrd" \
  --serve-web --web-port 0 --grpc-port 0 --serve-for 3600) >"$log" 2>&1 &
server=$!
trap 'kill -INT "$server" 2>/dev/null || true; wait "$server" 2>/dev/null || true; rm -rf "$work"' EXIT
url=
for _ in $(seq 1 600); do
  url=$(sed -n 's/^ibrod: live view at \([^ ]*\) .*/\1/p' "$log")
  [ -n "$url" ] && break
  kill -0 "$server" 2>/dev/null || { cat "$log" >&2; exit 1; }
  sleep 0.1
done
[ -n "$url" ] || { echo "live.sh: the run printed no page" >&2; cat "$log" >&2; exit 1; }
echo "live view at $url" >&2
NODE_PATH=$node_dir/node_modules node "$root/assets/viewer/screenshot.js" "$url" "$out" \
  --wait "$at" --max-wait "$at" --size "$size" --chromium "$chromium"
if grep -q "the run has ended" "$log"; then
  echo "live.sh: the run had ended before the capture; take it earlier (--at)" >&2
fi
kill -INT "$server" 2>/dev/null || true
wait "$server" 2>/dev/null || true
echo "at the capture, the run had reached:" >&2
grep -E '^(run|stopped) ' "$log" >&2 || cat "$log" >&2
if command -v pngquant >/dev/null; then
  pngquant --force --skip-if-larger --strip --quality 70-95 --output "$out" -- "$out" ||
    echo "live.sh: pngquant left $out as captured" >&2
fi
ls -l "$out" >&2
