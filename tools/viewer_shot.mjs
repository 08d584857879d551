#!/usr/bin/env node
// Screenshots of the pdeanim viewer in headless Chromium, driven by playwright-core.
//
//   node tools/viewer_shot.mjs JOB.json
//
// JOB.json: {"chromium": "/usr/bin/chromium", "timeout_ms": 30000,
//            "shots": [{"url": "http://127.0.0.1:PORT/?t=0&hud=0", "out": "a.png",
//                       "width": 640, "height": 480,
//                       "actions": [{"click": "#fwd"}, {"press": "Space"}, {"eval": "..."},
//                                   {"eval": "1 + 1", "as": "two"},
//                                   {"wait": 300}, {"waitFor": "__viewer.time > 0.5"},
//                                   {"shot": "b.png"}, {"state": "after"}]}]}
// Each shot opens the page, waits for window.__viewer.ready (or .error), saves a
// screenshot to "out" (if given), then runs the actions in order ("shot" saves another
// screenshot, "state" records window.__viewer under that name, "eval" with "as" records the
// expression's value). Prints one JSON object:
// {"shots": [{"url", "title", "viewer", "states", "console", "pageErrors"}], "requests": [...],
//  "failed": {url: errorText}} where "requests" lists every URL any page asked for and "failed"
// those that failed ("csp": stopped by the page's Content-Security-Policy, never sent). Exit 0 when every page got ready,
// 1 when one reported an error or timed out, 2 on bad usage, 3 when Chromium cannot start.
import fs from 'node:fs';
import { createRequire } from 'node:module';

const require = createRequire(import.meta.url);
const FLAGS = [
  '--no-sandbox', '--disable-gpu', '--enable-unsafe-swiftshader', '--use-angle=swiftshader',
  '--disable-quic', '--disable-background-networking', '--disable-component-update',
  '--disable-sync', '--no-first-run', '--disable-default-apps', '--disable-extensions',
  '--metrics-recording-only', '--disable-domain-reliability', '--no-pings',
];

if (process.argv.length !== 3) {
  console.error('usage: node tools/viewer_shot.mjs JOB.json');
  process.exit(2);
}
let job;
try {
  job = JSON.parse(fs.readFileSync(process.argv[2], 'utf8'));
} catch (err) {
  console.error(`${process.argv[2]}: cannot read the job (${err.message})`);
  process.exit(2);
}
let chromium;
try {
  ({ chromium } = require('playwright-core'));
} catch (err) {
  console.error('playwright-core is not installed: run `npm install` in the repository root');
  process.exit(2);
}

const timeout = job.timeout_ms ?? 30000;
let browser;
try {
  browser = await chromium.launch({ executablePath: job.chromium ?? '/usr/bin/chromium', headless: true, args: FLAGS, timeout });
} catch (err) {
  console.error(`cannot start Chromium: ${err.message}`);
  process.exit(3);
}

const snapshot = () => {
  const v = window.__viewer || {};
  const out = {};
  for (const [k, x] of Object.entries(v)) if (typeof x !== 'function' && k !== 'control') out[k] = x;
  return JSON.parse(JSON.stringify(out));
};

// The page's CSP forbids eval, so a string predicate is polled from here (page.evaluate
// goes through the DevTools protocol, which the CSP does not cover).
async function pollUntil(page, expression) {
  const deadline = Date.now() + timeout;
  while (!(await page.evaluate(expression))) {
    if (Date.now() > deadline) throw new Error(`timed out waiting for ${expression}`);
    await page.waitForTimeout(50);
  }
}

const requests = [];
const failed = {};
const results = [];
let ok = true;
try {
  for (const shot of job.shots) {
    const page = await browser.newPage({ viewport: { width: shot.width ?? 640, height: shot.height ?? 480 } });
    const consoleLines = [], pageErrors = [];
    page.on('request', (r) => requests.push(r.url()));
    page.on('requestfailed', (r) => { failed[r.url()] = r.failure() ? r.failure().errorText : 'failed'; });
    page.on('console', (m) => { if (m.type() === 'error' || m.type() === 'warning') consoleLines.push(`${m.type()}: ${m.text()}`); });
    page.on('pageerror', (e) => pageErrors.push(String(e)));
    const result = { url: shot.url, title: null, viewer: null, states: {}, console: consoleLines, pageErrors };
    try {
      await page.goto(shot.url, { timeout });
      await page.waitForFunction(() => window.__viewer && (window.__viewer.ready || window.__viewer.error), null, { timeout });
      // two animation frames so the first rAF render after ready has landed
      await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
      if (shot.out) await page.screenshot({ path: shot.out });
      for (const a of shot.actions ?? []) {
        if (a.click) await page.click(a.click);
        else if (a.press) await page.keyboard.press(a.press);
        else if (a.eval && a.as) result.states[a.as] = await page.evaluate(a.eval);
        else if (a.eval) await page.evaluate(a.eval);
        else if (a.wait) await page.waitForTimeout(a.wait);
        else if (a.waitFor) await pollUntil(page, a.waitFor);
        else if (a.shot) {
          await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
          await page.screenshot({ path: a.shot });
        } else if (a.state) result.states[a.state] = await page.evaluate(snapshot);
      }
      result.viewer = await page.evaluate(snapshot);
      result.title = await page.title();
      if (!result.viewer.ready) ok = false;
    } catch (err) {
      result.error = String(err && err.message ? err.message : err);
      try { result.viewer = await page.evaluate(snapshot); } catch { /* page gone */ }
      ok = false;
    }
    results.push(result);
    await page.close();
  }
} finally {
  await browser.close();
}
console.log(JSON.stringify({ shots: results, requests: [...new Set(requests)], failed }));
process.exit(ok ? 0 : 1);
