#!/usr/bin/env node
// The browser viewer end to end: starts ego3dposed replaying the demo sequence, opens the page it
// serves in headless Chromium and checks what a person would see: the page connects, poses
// arrive, the 3D skeleton moves (in the scene and in the canvas's pixels), both input frames are
// shown with the 2D skeleton over them, and the status panel shows a rate.
//
//   node tests/viewer/test_viewer.mjs --daemon build/bin/ego3dposed --config config/ego3dpose.yaml
//        [--screenshot page.png]
//
// Exit codes: 0 passed, 1 failed (with the reason), 77 skipped (no /usr/bin/chromium, or Node.js
// older than playwright-core supports).
// playwright-core comes from viewer/node_modules (installed by the build's `viewer` target).
// --url URL (for development) tests a page some other server already serves, without a daemon.
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import { createRequire } from 'node:module';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const CHROMIUM = '/usr/bin/chromium';
const NODE_MIN_MAJOR = 18;             // playwright-core 1.61.1 (the last for Node 18, Debian 12 has 18.19)
const CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync'];
const TOTAL_BUDGET_MS = 55_000;        // the whole test, under ctest's 60 s
const PORT_WAIT_MS = 20_000;           // the daemon loads its model before it listens
const CONNECT_WAIT_MS = 10_000;
const POSES_WANTED = 10;
const POSES_WAIT_MS = 20_000;
const MOVE_INTERVAL_MS = 1000;
const MOVE_MIN_M = 0.001;
const FRAMES_WAIT_MS = 10_000;
const STATUS_WAIT_MS = 5_000;
const MIN_OVERLAY_PIXELS = 50;         // a drawn 2D skeleton covers hundreds
const KILL_GRACE_MS = 5000;
const VIEWPORT = { width: 1280, height: 800 };

const repo = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');

class Failure extends Error {}

function parseArgs(argv) {
  const opts = {};
  const known = { '--daemon': 'daemon', '--config': 'config', '--screenshot': 'screenshot', '--url': 'url' };
  for (let i = 0; i < argv.length; i++) {
    const key = known[argv[i]];
    if (!key || i + 1 >= argv.length) {
      throw new Failure(`usage: test_viewer.mjs --daemon PATH --config PATH [--screenshot PATH] (bad argument '${argv[i]}')`);
    }
    opts[key] = argv[++i];
  }
  if (!opts.url && (!opts.daemon || !opts.config)) throw new Failure('--daemon and --config are required');
  return opts;
}

function log(line) {
  console.log(`viewer test: ${line}`);
}

// A port that was free a moment ago (the daemon binds it next; a clash fails the wait clearly).
function freePort() {
  return new Promise((resolve, reject) => {
    const server = net.createServer();
    server.on('error', reject);
    server.listen(0, '127.0.0.1', () => {
      const { port } = server.address();
      server.close(() => resolve(port));
    });
  });
}

function canConnect(port) {
  return new Promise((resolve) => {
    const socket = net.connect({ host: '127.0.0.1', port });
    const done = (ok) => { socket.destroy(); resolve(ok); };
    socket.once('connect', () => done(true));
    socket.once('error', () => done(false));
    socket.setTimeout(500, () => done(false));
  });
}

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

// The daemon, with the tail of its output kept for failure messages.
class Daemon {
  constructor(exe, args) {
    this.tail = [];
    this.exited = null;
    this.proc = spawn(exe, args, { stdio: ['ignore', 'pipe', 'pipe'] });
    this.exitPromise = new Promise((resolve) => {
      this.proc.once('exit', (code, signal) => {
        this.exited = signal ? `signal ${signal}` : `code ${code}`;
        resolve();
      });
      this.proc.once('error', (err) => {
        this.exited = `spawn error: ${err.message}`;
        resolve();
      });
    });
    for (const stream of [this.proc.stdout, this.proc.stderr]) {
      stream.setEncoding('utf8');
      stream.on('data', (text) => {
        this.tail.push(...text.split('\n').filter(Boolean));
        if (this.tail.length > 30) this.tail.splice(0, this.tail.length - 30);
      });
    }
  }

  output() {
    return this.tail.length ? `\n--- daemon output (last lines) ---\n${this.tail.join('\n')}` : ' (no output)';
  }

  // SIGTERM, then SIGKILL if it has not gone within the grace period.
  async stop() {
    if (this.exited !== null) return;
    this.proc.kill('SIGTERM');
    const killed = await Promise.race([this.exitPromise.then(() => false), sleep(KILL_GRACE_MS).then(() => true)]);
    if (killed && this.exited === null) {
      log(`daemon ignored SIGTERM for ${KILL_GRACE_MS / 1000} s; sending SIGKILL`);
      this.proc.kill('SIGKILL');
      await this.exitPromise;
    }
  }

  killNow() {
    if (this.exited === null) this.proc.kill('SIGKILL');
  }
}

async function startDaemon(opts) {
  for (const [flag, file] of [['--daemon', opts.daemon], ['--config', opts.config]]) {
    if (!fs.existsSync(file)) throw new Failure(`${flag} ${file}: no such file`);
  }
  const port = await freePort();
  const args = ['--config', opts.config, '--websocket-port', String(port), '--tcp-port', '0',
    '--json-port', '0', '--no-vmc', '--keep-serving', '--loop', 'true', '--log-level', 'warn'];
  log(`starting ${opts.daemon} ${args.join(' ')}`);
  const daemon = new Daemon(opts.daemon, args);
  state.daemon = daemon;
  const deadline = Date.now() + PORT_WAIT_MS;
  for (;;) {
    if (daemon.exited !== null) throw new Failure(`the daemon exited (${daemon.exited}) before listening on port ${port}${daemon.output()}`);
    if (await canConnect(port)) break;
    if (Date.now() > deadline) throw new Failure(`the daemon did not listen on port ${port} within ${PORT_WAIT_MS / 1000} s${daemon.output()}`);
    await sleep(100);
  }
  return port;
}

// The page's files must be there before a browser makes sense of anything.
async function checkServed(url) {
  let res;
  try {
    res = await fetch(url);
  } catch (err) {
    throw new Failure(`GET ${url} failed: ${err.cause?.message || err.message}`);
  }
  const body = await res.text();
  if (res.status !== 200 || !body.includes('ego3dpose viewer')) {
    throw new Failure(`GET ${url} answered ${res.status} without the viewer page (is the bundle in ` +
      `<build>/share/ego3dpose/viewer? the cmake target 'viewer' builds it): ${body.slice(0, 200)}`);
  }
}

function loadPlaywright() {
  const require = createRequire(path.join(repo, 'viewer', 'package.json'));
  try {
    return require('playwright-core');
  } catch (err) {
    throw new Failure(`cannot load playwright-core from ${path.join(repo, 'viewer', 'node_modules')} ` +
      `(run 'npm ci' in viewer/; the cmake target 'viewer' does): ${err.message}`);
  }
}

// What the page says about itself, for failure messages.
async function pageState(page) {
  try {
    return await page.evaluate(() => {
      const v = window.ego3dposeViewer;
      const pill = document.getElementById('conn');
      return `connection pill '${pill ? pill.textContent : '?'}'${pill && pill.title ? ` (${pill.title})` : ''}, ` +
        (v ? `connected ${v.connected}, ${v.poses} poses, ${v.frames} frames, ${v.imagesShown()} images shown`
          : 'window.ego3dposeViewer missing (did viewer.js load?)');
    });
  } catch (err) {
    return `page state unavailable: ${err.message}`;
  }
}

async function waitUntil(page, fn, arg, timeoutMs, what) {
  try {
    await page.waitForFunction(fn, arg, { timeout: timeoutMs, polling: 100 });
  } catch (err) {
    if (!/Timeout/i.test(err.message)) throw err;
    throw new Failure(`${what} within ${timeoutMs / 1000} s; ${await pageState(page)}${state.pageErrors()}`);
  }
}

const state = {
  daemon: null,
  context: null,
  page: null,
  screenshotWritten: false,
  userDataDir: null,
  errors: [],
  pageErrors() {
    return this.errors.length ? `\n--- page errors ---\n${this.errors.slice(0, 10).join('\n')}` : '';
  },
};

async function run(opts) {
  const { chromium } = loadPlaywright();
  let url = opts.url;
  if (!url) {
    const port = await startDaemon(opts);
    url = `http://127.0.0.1:${port}/`;
  }
  await checkServed(url);

  state.userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'ego3dpose-viewer-test-'));
  state.context = await chromium.launchPersistentContext(state.userDataDir, {
    executablePath: CHROMIUM,
    headless: true,
    args: CHROMIUM_ARGS,
    viewport: VIEWPORT,
  });
  const page = state.context.pages()[0] || await state.context.newPage();
  state.page = page;
  page.on('pageerror', (err) => state.errors.push(`uncaught: ${err.message}`));
  page.on('console', (msg) => { if (msg.type() === 'error') state.errors.push(`console: ${msg.text()}`); });
  await page.goto(url, { waitUntil: 'load' });
  if ((await page.title()) !== 'ego3dpose viewer') throw new Failure(`page title is '${await page.title()}'`);

  await waitUntil(page, () => window.ego3dposeViewer?.connected === true, null, CONNECT_WAIT_MS,
    'the page did not connect to the WebSocket');
  log('page connected');
  await waitUntil(page, (n) => window.ego3dposeViewer.poses >= n, POSES_WANTED, POSES_WAIT_MS,
    `fewer than ${POSES_WANTED} poses arrived`);
  log(`${POSES_WANTED}+ poses arrived`);

  // The skeleton moves: in the scene graph, and on screen.
  const canvas = page.locator('#canvas3d');
  const sample = async () => ({
    positions: await page.evaluate(() => window.ego3dposeViewer.skeletonPositions()),
    pixels: await canvas.screenshot(),
  });
  const before = await sample();
  await sleep(MOVE_INTERVAL_MS);
  const after = await sample();
  const n = before.positions.length;
  if (n === 0) throw new Failure(`skeletonPositions() is empty: no 3D joints drawn; ${await pageState(page)}`);
  if (after.positions.length !== n) {
    throw new Failure(`the number of drawn 3D points changed from ${n} to ${after.positions.length}`);
  }
  let moved = 0;
  for (let i = 0; i < n; i++) {
    for (let k = 0; k < 3; k++) {
      const d = Math.abs(after.positions[i][k] - before.positions[i][k]);
      if (!Number.isFinite(d)) throw new Failure(`drawn 3D point ${i} is not finite: ${after.positions[i]}`);
      moved = Math.max(moved, d);
    }
  }
  if (moved <= MOVE_MIN_M) {
    throw new Failure(`the drawn skeleton did not move in ${MOVE_INTERVAL_MS} ms: largest change ` +
      `${(moved * 1000).toFixed(3)} mm over ${n} points (poses ${await page.evaluate(() => window.ego3dposeViewer.poses)})`);
  }
  log(`skeleton moved (largest change ${(moved * 1000).toFixed(1)} mm over ${n} drawn points)`);
  // Identical PNG bytes from one encoder mean identical pixels, and different bytes different pixels.
  if (before.pixels.equals(after.pixels)) {
    throw new Failure(`the 3D canvas's pixels did not change in ${MOVE_INTERVAL_MS} ms although the skeleton moved (is WebGL rendering?)${state.pageErrors()}`);
  }
  log('3D canvas pixels changed');

  // Both input frames, with the 2D skeleton drawn over them.
  await waitUntil(page, () => window.ego3dposeViewer.frames >= 2 && window.ego3dposeViewer.imagesShown() === 2,
    null, FRAMES_WAIT_MS, 'frame messages did not arrive or both eye images were not shown');
  const eyes = await page.evaluate(() => [...document.querySelectorAll('.eye')].map((eye) => {
    const count = (canvas, test) => {
      const data = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
      let c = 0;
      for (let i = 0; i < data.length; i += 4) if (test(data, i)) c++;
      return c;
    };
    return {
      name: eye.querySelector('figcaption').textContent,
      overlay: count(eye.querySelector('.eye-overlay'), (d, i) => d[i + 3] > 0),
      image: count(eye.querySelector('.eye-image'), (d, i) => d[i] + d[i + 1] + d[i + 2] > 0),
    };
  }));
  for (const eye of eyes) {
    if (eye.image === 0) throw new Failure(`the ${eye.name} image canvas is all black`);
    if (eye.overlay < MIN_OVERLAY_PIXELS) {
      throw new Failure(`the ${eye.name} 2D overlay has ${eye.overlay} drawn pixels (want ≥ ${MIN_OVERLAY_PIXELS}): no 2D skeleton drawn`);
    }
  }
  log(`both eye images shown, 2D overlays drawn (${eyes.map((e) => `${e.name} ${e.overlay} px`).join(', ')})`);

  // The status panel: the page's own pose rate, and the server's figures once a status arrived.
  await waitUntil(page, () => document.getElementById('server-rate').textContent.includes('/'), null,
    STATUS_WAIT_MS, 'no status message reached the panel');
  const panel = await page.evaluate(() => ({
    poseRate: document.getElementById('pose-rate').textContent,
    serverRate: document.getElementById('server-rate').textContent,
    latency: document.getElementById('latency').textContent,
    state: document.getElementById('state').textContent,
  }));
  if (!(parseFloat(panel.poseRate) > 0)) throw new Failure(`the status panel's pose rate reads '${panel.poseRate}'`);
  log(`status panel: ${panel.poseRate} poses/s, server in/out ${panel.serverRate}, latency ${panel.latency}, state ${panel.state}`);

  await writeScreenshot(opts);
  if (state.errors.length) throw new Failure(`the page reported errors${state.pageErrors()}`);
  const counts = await page.evaluate(() => [window.ego3dposeViewer.poses, window.ego3dposeViewer.frames]);
  return `${counts[0]} poses, ${counts[1]} frames`;
}

// The whole page, on success and (for the failure's story) on failure.
async function writeScreenshot(opts) {
  if (!opts?.screenshot || !state.page || state.screenshotWritten) return;
  state.screenshotWritten = true;
  await state.page.screenshot({ path: opts.screenshot, timeout: 5000 });
  log(`screenshot written to ${opts.screenshot}`);
}

async function cleanup() {
  if (state.context) await state.context.close().catch(() => {});
  state.context = null;
  if (state.daemon) {
    await state.daemon.stop();
    if (state.daemon.exited && !/^code 0$|SIGTERM/.test(state.daemon.exited)) {
      log(`note: the daemon ended with ${state.daemon.exited}`);
    }
  }
  if (state.userDataDir) fs.rmSync(state.userDataDir, { recursive: true, force: true });
  state.userDataDir = null;
}

async function main() {
  let opts;
  try {
    opts = parseArgs(process.argv.slice(2));
  } catch (err) {
    console.error(`viewer test: ${err.message}`);
    return 1;
  }
  if (!fs.existsSync(CHROMIUM)) {
    console.log(`viewer test: skipped: ${CHROMIUM} is missing (scripts/setup.sh installs chromium)`);
    return 77;
  }
  const nodeMajor = Number(process.versions.node.split('.')[0]);
  if (nodeMajor < NODE_MIN_MAJOR) {
    console.log(`viewer test: skipped: playwright-core needs Node.js ${NODE_MIN_MAJOR} or newer; this is ${process.version}`);
    return 77;
  }
  // Whatever happens, the daemon does not outlive the test.
  process.on('exit', () => state.daemon?.killNow());
  for (const signal of ['SIGINT', 'SIGTERM']) {
    process.on(signal, () => { cleanup().finally(() => process.exit(1)); });
  }

  let watchdog;
  const timedOut = new Promise((_, reject) => {
    watchdog = setTimeout(() => reject(new Failure(`the test ran over its ${TOTAL_BUDGET_MS / 1000} s budget`)), TOTAL_BUDGET_MS);
  });
  const start = Date.now();
  let code = 0;
  try {
    const summary = await Promise.race([run(opts), timedOut]);
    log(`passed in ${((Date.now() - start) / 1000).toFixed(1)} s (${summary})`);
  } catch (err) {
    console.error(`viewer test: FAILED: ${err instanceof Failure ? err.message : err.stack || err}`);
    code = 1;
    await writeScreenshot(opts).catch((e) => log(`no screenshot: ${e.message}`));
  } finally {
    clearTimeout(watchdog);
    await cleanup();
  }
  return code;
}

process.exitCode = await main();
