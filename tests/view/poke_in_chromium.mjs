// A person's poke, in a real browser: headless Debian chromium (WebGL by SwiftShader) driven by the
// pinned playwright-core, against a running gf-view. Checks that WebGL is up and the console stays
// clean, drags the probe into the model with the mouse, and that the force the page shows equals
// gf-simulate --stream's for the same command line to 1e-6 relative, in depth and force mode, and
// that the pixels under the probe changed. Saves a screenshot.
//
//   node poke_in_chromium.mjs URL MODEL GF_SIMULATE SCREENSHOT.png [COMPRESSED]
// With COMPRESSED (gf-view's second model), the page also switches to it and pokes it.
// Exit 0: passed; 1: failed; 77: chromium cannot start here (skipped, with the reason).
import { createRequire } from 'node:module';
import { execFileSync } from 'node:child_process';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const [url, model, simulate, screenshot, compressed] = process.argv.slice(2);
const here = path.dirname(fileURLToPath(import.meta.url));
const require = createRequire(path.join(here, '../../lib/view/web/package.json'));
const { chromium } = require('playwright-core');

let passed = 0, failed = 0;
function check(ok, what, detail = '') {
  if (ok) passed++; else failed++;
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}${detail ? ': ' + detail : ''}`);
}

function streamForce(lines, file = model) {
  const out = execFileSync(simulate, [file, '--stream', '-q'], { input: lines + '\nquit\n', encoding: 'utf8' });
  const solve = out.split('\n').filter((l) => l.startsWith('ok force ')).pop();
  if (!solve) throw new Error(`gf-simulate gave no solve reply:\n${out}`);
  return solve.split(' ').slice(2, 5).map(Number);
}

function relativeDifference(a, b) {
  const d = Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
  return d / Math.max(Math.hypot(...b), 1e-300);
}

const chromiumArgs = ['--no-sandbox', '--enable-unsafe-swiftshader', '--disable-background-networking',
  '--disable-component-update', '--disable-sync', '--no-first-run', '--disable-quic', '--no-proxy-server'];
let browser;
try {
  browser = await chromium.launch({ executablePath: process.env.GF_CHROMIUM || '/usr/bin/chromium', headless: true,
    args: chromiumArgs, timeout: 60000 });
} catch (e) {
  console.log(`SKIP: chromium cannot start here: ${String(e.message).split('\n')[0]}`);
  process.exit(77);
}

try {
  const page = await browser.newPage({ viewport: { width: 960, height: 640 } });
  const consoleErrors = [];
  page.on('console', (m) => { if (m.type() === 'error') consoleErrors.push(m.text()); });
  page.on('pageerror', (e) => consoleErrors.push(String(e)));
  await page.goto(url);
  await page.waitForFunction(() => window.gfView !== undefined, null, { timeout: 30000 });
  await page.evaluate(() => window.gfView.ready);
  const webgl = await page.evaluate(() => window.gfView.webgl);
  check(webgl >= 1, 'WebGL context is up', `WebGL ${webgl}`);

  // The canvas pixels (RGBA) in a square around a CSS pixel.
  const pixels = (x, y, r) => page.evaluate(([x, y, r]) => {
    const c = document.querySelector('#view canvas');
    const t = document.createElement('canvas');
    t.width = c.width; t.height = c.height;
    const g = t.getContext('2d');
    g.drawImage(c, 0, 0);
    return Array.from(g.getImageData(Math.round(x - r), Math.round(y - r), 2 * r, 2 * r).data);
  }, [x, y, r]);
  const idle = () => page.waitForFunction(() => !window.gfView.state.inFlight && !window.gfView.state.pending);

  // A real mouse drag, starting on the model where the page's own picking finds it.
  const start = await page.evaluate(() => {
    for (let dy = 0; dy < 200; dy += 10)
      for (const s of [1, -1]) {
        const x = window.innerWidth / 2, y = window.innerHeight / 2 - s * dy;
        if (window.gfView.pick(x, y)) return [x, y];
      }
    return null;
  });
  check(start !== null, 'the page picks the model under the mouse');
  const [x0, y0] = start;
  const before = await pixels(x0, y0, 24);
  const framesBefore = await page.evaluate(() => window.gfView.state.frames);
  await page.mouse.move(x0, y0);
  await page.mouse.down();
  await page.mouse.move(x0 + 8, y0 + 5, { steps: 4 });
  await page.mouse.up();
  await idle();
  const frames = await page.evaluate(() => window.gfView.state.frames);
  check(frames > framesBefore, 'the drag produced frames', `${frames - framesBefore}`);
  const shown = await page.evaluate(() => ({
    command: document.body.dataset.command,
    force: document.getElementById('force').dataset.force.split(' ').map(Number),
    contact: Number(document.getElementById('contact').textContent),
  }));
  check(shown.contact > 0, 'the probe is in contact', `${shown.contact} vertices`);
  const want = streamForce(shown.command);
  const rel = relativeDifference(shown.force, want);
  check(rel <= 1e-6, 'the shown force equals gf-simulate --stream for the same line',
    `page ${shown.force.join(' ')} stream ${want.join(' ')} relative ${rel.toExponential(2)}`);
  // The pixels under the probe (the probe where the drag ended: its on-screen centre).
  const centre = await page.evaluate(() => {
    const c = window.gfView.probeCentre();
    return c ? window.gfView.screenOf([c.x, c.y, c.z]) : null;
  });
  // The surface alone: the probe and the arrow hidden while the pixels are read.
  await page.evaluate(() => window.gfView.surfaceOnly(true));
  const after = await pixels(x0, y0, 24);
  await page.evaluate(() => window.gfView.surfaceOnly(false));
  let changed = 0;
  for (let i = 0; i < before.length; i += 4)
    if (Math.abs(before[i] - after[i]) + Math.abs(before[i + 1] - after[i + 1]) + Math.abs(before[i + 2] - after[i + 2]) > 24)
      changed++;
  check(changed > before.length / 4 / 10, 'the surface pixels under the probe changed (probe hidden)', `${changed} of ${before.length / 4}`);
  check(centre !== null && Math.hypot(centre[0] - x0, centre[1] - y0) < 60, 'the probe is drawn where the mouse pressed');

  // Force mode: the page asks for the force just shown; the server finds the depth.
  const target = Math.hypot(...shown.force);
  await page.selectOption('#mode', 'force');
  await page.fill('#value', String(target));
  await page.mouse.move(x0, y0);
  await page.mouse.down();
  await page.mouse.up();
  await idle();
  const pressed = await page.evaluate(() => ({
    command: document.body.dataset.command,
    force: document.getElementById('force').dataset.force.split(' ').map(Number),
  }));
  check(pressed.command.startsWith('probe press '), 'force mode sends probe press', pressed.command.split('\n')[0]);
  const wantPress = streamForce(pressed.command);
  const relPress = relativeDifference(pressed.force, wantPress);
  check(relPress <= 1e-6, 'force mode: the shown force equals gf-simulate --stream', `relative ${relPress.toExponential(2)}`);
  // Normal force -F·n̂ at the target (the normal is the command's).
  const n = pressed.command.split('\n')[0].split(' ').slice(5, 8).map(Number);
  const nl = Math.hypot(...n);
  const normalForce = -(pressed.force[0] * n[0] + pressed.force[1] * n[1] + pressed.force[2] * n[2]) / nl;
  check(Math.abs(normalForce - target) <= 1e-6 * target, 'force mode reaches the target normal force',
    `${normalForce} vs ${target}`);

  await page.selectOption('#mode', 'depth');
  // Back to the depth poke for the picture.
  await page.mouse.move(x0, y0);
  await page.mouse.down();
  await page.mouse.up();
  await idle();
  if (screenshot) await page.screenshot({ path: screenshot });

  if (compressed) {
    // The model switch: a new connection on model 1, then the same poke there.
    await page.selectOption('#model', '1');
    await page.waitForFunction(() => window.gfView.state.loadedModel === 1);
    await page.mouse.move(x0, y0);
    await page.mouse.down();
    await page.mouse.up();
    await idle();
    const other = await page.evaluate(() => ({
      command: document.body.dataset.command,
      force: document.getElementById('force').dataset.force.split(' ').map(Number),
      title: document.title,
    }));
    const wantOther = streamForce(other.command, compressed);
    const relOther = relativeDifference(other.force, wantOther);
    check(relOther <= 1e-6 && Math.hypot(...other.force) > 0, 'after the switch the compressed model answers as gf-simulate does',
      `${other.title}: relative ${relOther.toExponential(2)}`);
    await page.selectOption('#model', '0');
    await page.waitForFunction(() => window.gfView.state.loadedModel === 0);
  }

  const reset = await page.evaluate(async () => {
    await window.gfView.reset();
    return document.getElementById('force').dataset.force;
  });
  check(reset === '0 0 0', 'reset clears the probe', reset);
  check(consoleErrors.length === 0, 'no console errors', consoleErrors.join(' | '));
} catch (e) {
  check(false, 'the browser test ran to its end', String(e.stack || e));
} finally {
  await browser.close();
}
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
