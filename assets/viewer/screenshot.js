// Screenshots Rerun's web viewer with a headless Chromium (puppeteer-core).
//
//   node screenshot.js URL OUT.png [--wait SECONDS] [--max-wait SECONDS] [--size WxH] [--chromium PATH]
//
// Run by assets/viewer/screenshot.sh, which serves the recording and installs
// puppeteer-core into target/. The viewer renders with WebGL on SwiftShader
// (software), so it needs a minute or more to load its WebAssembly, stream
// the recording and draw. After `--wait` seconds the page is captured every
// 5 s until two captures in a row are identical (the viewer has loaded the
// whole recording and stopped redrawing), or until `--max-wait` seconds.
// puppeteer-core is found through NODE_PATH (screenshot.sh sets it).
const puppeteer = require("puppeteer-core");
const { mkdtempSync, rmSync, writeFileSync } = require("node:fs");
const { tmpdir } = require("node:os");
const { join } = require("node:path");

function usage(msg) {
  console.error(`screenshot.js: ${msg}`);
  console.error("usage: node screenshot.js URL OUT.png [--wait SECONDS] [--max-wait SECONDS] [--size WxH] [--chromium PATH]");
  process.exit(2);
}

const args = process.argv.slice(2);
const positional = [];
const opts = { wait: 45, "max-wait": 600, size: "1600x900", chromium: "/usr/bin/chromium" };
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  if (a.startsWith("--")) {
    const key = a.slice(2);
    if (!(key in opts)) usage(`unknown option ${a}`);
    if (i + 1 >= args.length) usage(`${a} needs a value`);
    opts[key] = args[++i];
  } else {
    positional.push(a);
  }
}
if (positional.length !== 2) usage("expected URL and OUT.png");
const [url, out] = positional;
const wait = Number(opts.wait);
if (!Number.isFinite(wait) || wait < 0) usage(`--wait ${opts.wait}: expected seconds >= 0`);
const maxWait = Number(opts["max-wait"]);
if (!Number.isFinite(maxWait) || maxWait < wait) {
  usage(`--max-wait ${opts["max-wait"]}: expected seconds >= --wait (${wait})`);
}
const m = /^(\d+)x(\d+)$/.exec(opts.size);
if (!m) usage(`--size ${opts.size}: expected WIDTHxHEIGHT, e.g. 1600x900`);
const [width, height] = [Number(m[1]), Number(m[2])];

async function main() {
  const profile = mkdtempSync(join(tmpdir(), "ibrod-viewer-chromium-"));
  const browser = await puppeteer.launch({
    executablePath: opts.chromium,
    headless: true,
    userDataDir: profile,
    defaultViewport: { width, height, deviceScaleFactor: 1 },
    args: [
      "--headless=new",
      "--no-sandbox",
      "--use-angle=swiftshader",
      "--enable-unsafe-swiftshader",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
      "--no-first-run",
      `--window-size=${width},${height}`,
    ],
  });
  try {
    const page = await browser.newPage();
    page.on("pageerror", (e) => console.error(`page error: ${e.message}`));
    await page.goto(url, { waitUntil: "load", timeout: 120_000 });
    await page.waitForSelector("canvas", { timeout: 120_000 });
    const sleep = (s) => new Promise((r) => setTimeout(r, s * 1000));
    const start = Date.now();
    await sleep(wait);
    let last = await page.screenshot();
    let stable = false;
    while (!stable && (Date.now() - start) / 1000 + 5 <= maxWait) {
      await sleep(5);
      const shot = await page.screenshot();
      stable = Buffer.compare(shot, last) === 0;
      last = shot;
    }
    writeFileSync(out, last);
    const secs = ((Date.now() - start) / 1000).toFixed(0);
    const how = stable ? "the page had stopped changing" : "the page was still changing";
    console.error(`wrote ${out} (${width}x${height}) after ${secs} s; ${how}`);
  } finally {
    await browser.close();
    rmSync(profile, { recursive: true, force: true });
  }
}

main().catch((e) => {
  console.error(`screenshot.js: ${e.message}`);
  process.exit(1);
});
