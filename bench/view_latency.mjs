// gf-view's latency, from the mouse event to the new frame on screen, in headless chromium:
//
//   node bench/view_latency.mjs GF_VIEW MODEL [--moves N] [--json FILE] [--replay GF_SIMULATE] [--screenshot PNG]
//   (or: cmake --build build --target bench_view, with GF_VIEW_BENCH_MODEL=PATH; the dragon when present)
//
// Starts gf-view on a free port, opens the page, presses the probe into the model with the mouse
// and drags it over the surface, one pointer move at a time (each waits for its frame: the
// latency of one event, not a throughput). Per move: event → frame presented (the
// requestAnimationFrame after the mesh update, the page's own measurement from the event's
// timestamp), the server's solve, field-and-encode and send times (from the frame header; a
// frame's send time is that of the frame before it), and the page's update time. Prints median
// and p95 of each and the server's share of the latency. --replay runs the same command lines
// through gf-simulate --stream afterwards: the solve times without a browser on the same cores. Exit 0; 77 when a model or chromium is
// missing (a message says which).
import { execFileSync, spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const args = process.argv.slice(2);
const flag = (name, fallback) => {
  const i = args.indexOf(name);
  if (i < 0) return fallback;
  const v = args[i + 1];
  args.splice(i, 2);
  return v;
};
const moves = Number(flag('--moves', '200'));
const jsonOut = flag('--json', '');
const replay = flag('--replay', '');
const shot = flag('--screenshot', '');
const [gfView, model] = args;
if (!gfView || !model) {
  console.error('usage: node bench/view_latency.mjs GF_VIEW MODEL [--moves N] [--json FILE]');
  process.exit(2);
}
if (!fs.existsSync(model)) {
  console.log(`view_latency: skipped: no model ${model}`);
  process.exit(77);
}
const here = path.dirname(fileURLToPath(import.meta.url));
const require = createRequire(path.join(here, '../lib/view/web/package.json'));
const { chromium } = require('playwright-core');

const server = spawn(gfView, [model, '--port', '0', '-q'], { stdio: ['ignore', 'ignore', 'pipe'] });
const url = await new Promise((resolve, reject) => {
  let err = '';
  server.stderr.on('data', (d) => {
    err += d;
    const m = /gf-view: serving (\S+)/.exec(err);
    if (m) resolve(m[1]);
  });
  server.on('exit', (code) => reject(new Error(`gf-view exited ${code}: ${err}`)));
});

let browser;
try {
  browser = await chromium.launch({ executablePath: process.env.GF_CHROMIUM || '/usr/bin/chromium', headless: true,
    args: ['--no-sandbox', '--enable-unsafe-swiftshader', '--disable-background-networking', '--disable-component-update',
      '--disable-sync', '--no-first-run', '--disable-quic', '--no-proxy-server'] });
} catch (e) {
  console.log(`view_latency: skipped: chromium cannot start: ${String(e.message).split('\n')[0]}`);
  server.kill();
  process.exit(77);
}

const quantile = (xs, q) => {
  const s = [...xs].sort((a, b) => a - b);
  return s[Math.min(s.length - 1, Math.floor(q * (s.length - 1) + 0.5))];
};
try {
  const page = await browser.newPage({ viewport: { width: 960, height: 640 } });
  await page.goto(url);
  await page.waitForFunction(() => window.gfView !== undefined);
  await page.evaluate(() => window.gfView.ready);
  const info = await page.evaluate(() => ({ n: window.gfView.state.n, model: window.gfView.state.models[0] }));
  // A path over the model: points the page's picking finds on a circle around the view's centre.
  const pathPts = await page.evaluate((count) => {
    const pts = [];
    const cx = window.innerWidth / 2, cy = window.innerHeight / 2;
    for (let r = 40; r >= 0 && pts.length === 0; r -= 10)
      for (let i = 0; i < count; i++) {
        const a = (2 * Math.PI * i) / count;
        const x = cx + r * Math.cos(a), y = cy + r * Math.sin(a);
        if (window.gfView.pick(x, y)) pts.push([x, y]);
      }
    return pts;
  }, Math.max(moves, 1));
  if (pathPts.length === 0) throw new Error('the page picks no point of the model near the centre of the view');
  const idle = () => page.waitForFunction(() => !window.gfView.state.inFlight && !window.gfView.state.pending,
    null, { polling: 'raf' });
  await page.mouse.move(...pathPts[0]);
  await page.mouse.down();
  await idle();
  await page.evaluate(() => {
    const s = window.gfView.state;
    s.latencies.length = s.arrivals.length = s.updates.length = s.servers.length = 0;
    s.headers = [];
  });
  const headers = [], commands = [];
  for (let i = 0; i < moves; i++) {
    const [x, y] = pathPts[(i + 1) % pathPts.length];
    await page.mouse.move(x, y);
    await idle();
    headers.push(await page.evaluate(() => window.gfView.state.lastFrame));
    commands.push(await page.evaluate(() => window.gfView.state.lastCommand));
  }
  if (shot) await page.screenshot({ path: shot });
  await page.mouse.up();
  const s = await page.evaluate(() => ({ lat: window.gfView.state.latencies, upd: window.gfView.state.updates,
    arr: window.gfView.state.arrivals }));
  const lat = s.lat.filter(Number.isFinite), upd = s.upd, arr = s.arr.filter(Number.isFinite);
  const solve = headers.map((h) => h.solveUs / 1000), field = headers.map((h) => h.fieldUs / 1000);
  const send = headers.slice(1).map((h) => h.sendUs / 1000);
  const srv = headers.slice(1).map((h) => (h.solveUs + h.fieldUs + h.sendUs) / 1000);
  const contact = headers.map((h) => h.contact);
  const row = (name, xs) => console.log(`${name.padEnd(34)} median ${quantile(xs, 0.5).toFixed(3).padStart(8)} ms   p95 ${quantile(xs, 0.95).toFixed(3).padStart(8)} ms`);
  console.log(`view_latency: ${model}: ${info.n} vertices, ${info.model.kind}; ${lat.length} mouse moves, ` +
    `${quantile(contact, 0.5)} contact vertices (median)`);
  row('event -> frame presented', lat);
  row('event -> frame received', arr);
  row('server: solve', solve);
  row('server: field + quantise', field);
  row('server: send', send);
  row('server: total', srv);
  row('page: update (mesh, colours, draw)', upd);
  const share = quantile(srv, 0.5) / quantile(lat, 0.5);
  console.log(`server share of the median latency: ${(100 * share).toFixed(1)} %; goal <= 33 ms: ` +
    `${quantile(lat, 0.5) <= 33 ? 'met' : 'not met'} at the median, ${quantile(lat, 0.95) <= 33 ? 'met' : 'not met'} at p95`);
  let replayed = null;
  if (replay) {
    const out = execFileSync(replay, [model, '--stream', '-q'], { input: commands.join('\n') + '\nquit\n',
      encoding: 'utf8', maxBuffer: 1 << 26 });
    replayed = out.split('\n').filter((l) => l.startsWith('ok force ')).map((l) => Number(/ us (\S+)/.exec(l)[1]) / 1000);
    row('gf-simulate --stream: solve', replayed);
  }
  if (jsonOut) {
    const q = (xs) => ({ median: quantile(xs, 0.5), p95: quantile(xs, 0.95) });
    fs.writeFileSync(jsonOut, JSON.stringify({ model, vertices: info.n, kind: info.model.kind, moves: lat.length,
      latency_ms: q(lat), received_ms: q(arr), solve_ms: q(solve), field_ms: q(field), send_ms: q(send), server_ms: q(srv),
      page_update_ms: q(upd), server_share: share, stream_solve_ms: replayed ? q(replayed) : null }, null, 1) + '\n');
  }
} finally {
  await browser.close();
  server.kill();
}
