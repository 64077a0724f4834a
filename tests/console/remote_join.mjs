// A viewer joining a running session (remote_join_test.py runs it inside the `remote` network
// namespace): Debian's chromium, headless, driven by playwright-core. Logs in through the page's
// own form, then loads the page JOINS times (a new tab each time, the log-in cookie kept) and
// measures each time, from the navigation's start (the page's performance.now() origin):
//   emg_ms     the first EMG point on the page (#emg-points > 0)
//   sample_ms  the first sample the page counted (window.rehabConsole.stats), when it offers one
// A join that shows no EMG point within LIMIT_S seconds is recorded with its error and what the
// page shows; one whose page does not even answer (the browser starved) is repeated, at most 5 in a
// run. Writes {"joins": [...], "disturbed": [...]} to RESULT_JSON and prints one line per join.
//
// usage: node remote_join.mjs URL USER PASSWORD BED JOINS LIMIT_S RESULT_JSON CHROMIUM
import { writeFileSync } from "node:fs";

let chromium;
try {
  ({ chromium } = await import("playwright-core"));
} catch (err) {
  console.error(`remote_join.mjs: playwright-core is not installed (${err.code ?? err.message}); npm ci --prefix tests/console`);
  process.exit(1);
}
if (process.argv.length !== 10) {
  console.error("usage: node remote_join.mjs URL USER PASSWORD BED JOINS LIMIT_S RESULT_JSON CHROMIUM");
  process.exit(2);
}
const [url, user, password, bed, joinsArg, limitArg, resultFile, executablePath] = process.argv.slice(2);
const JOINS = Number(joinsArg);
const LIMIT_MS = Number(limitArg) * 1000;

// Runs in the page: the first moment (performance.now(), ms since the navigation started) at which
// the page shows an EMG point, and at which its own statistics count a sample; polled every 10 ms
// from the first script the page runs, so the figures do not depend on how often the test looks.
const PROBE = `(() => {
  const t = { emg: null, sample: null, stats: null };
  window.__rehabJoin = t;
  const count = (s) => {
    if (!s || typeof s !== "object") return 0;
    for (const k of ["samples", "sample_count", "samples_received", "messages", "frames"]) {
      if (typeof s[k] === "number") return s[k];
    }
    if (s.topics && typeof s.topics === "object") {
      return Object.values(s.topics).reduce((a, v) => a + (typeof v === "number" ? v : (v && v.count) || 0), 0);
    }
    return 0;
  };
  const poll = () => {
    const el = document.querySelector("#emg-points");
    if (t.emg === null && el && Number(el.textContent) > 0) t.emg = performance.now();
    const stats = window.rehabConsole && window.rehabConsole.stats;
    const s = typeof stats === "function" ? stats() : stats;
    if (t.sample === null && count(s) > 0) { t.sample = performance.now(); }
    if (s) t.stats = s;
    if (t.emg === null || t.sample === null) setTimeout(poll, 10);
  };
  poll();
})();`;

const browser = await chromium.launch({
  executablePath,
  headless: true,
  args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run", "--no-default-browser-check"],
});
const joins = [];
const disturbed = [];
const MAX_REPEATS = 5;
let exitCode = 0;
try {
  const context = await browser.newContext();
  await context.addInitScript({ content: PROBE });

  // Log in through the page's form once.
  const first = await context.newPage();
  await first.goto(url, { waitUntil: "load", timeout: 30000 });
  await first.waitForSelector("#login-form", { state: "visible", timeout: 15000 });
  await first.fill("#login-user", user);
  await first.fill("#login-password", password);
  await first.click("#login-submit");
  await first.waitForSelector("#bed-view, #overview-section", { state: "visible", timeout: 15000 });
  const me = await first.evaluate(async () => (await fetch("/api/me")).json());
  console.log(`logged in through the page's form: user ${me.user}, role ${me.role}, can_command ${me.can_command}`);
  await first.close();

  let repeats = 0;
  for (let n = 1; n <= JOINS; n++) {
    const page = await context.newPage();
    const entry = { n };
    const t0 = Date.now();
    try {
      await page.goto(url, { waitUntil: "commit", timeout: LIMIT_MS });
      entry.commit_ms = Date.now() - t0;
      // A page that opens on the overview shows the bed's tile: follow the bed as a viewer would.
      const deadline = t0 + LIMIT_MS;
      let clicked = false;
      for (;;) {
        const got = await page.evaluate(() => window.__rehabJoin && window.__rehabJoin.emg);
        if (got !== null && got !== undefined) break;
        if (Date.now() > deadline) throw new Error(`no EMG point on the page within ${LIMIT_MS / 1000} s`);
        if (!clicked) {
          const tile = await page.$(`#overview .bed-tile[data-bed="${bed}"]`);
          const bedView = await page.$("#bed-view:not([hidden])");
          if (tile && !bedView) {
            await tile.click({ position: { x: 4, y: 4 } }); // its corner, away from its STOP button
            clicked = true;
            entry.clicked_tile = true;
          }
        }
        await page.waitForTimeout(20);
      }
      const r = await page.evaluate(() => ({ ...window.__rehabJoin }));
      entry.emg_ms = r.emg;
      // The sample count may lag its first EMG point by a poll; give it a moment.
      if (r.sample === null) {
        await page.waitForFunction(() => window.__rehabJoin.sample !== null, null, { timeout: 2000 }).catch(() => {});
      }
      const r2 = await page.evaluate(() => ({ ...window.__rehabJoin }));
      entry.sample_ms = r2.sample;
      entry.points = await page.$eval("#emg-points", (el) => Number(el.textContent)).catch(() => null);
      if (n === 1 && r2.stats) console.log(`window.rehabConsole.stats (join 1): ${JSON.stringify(r2.stats).slice(0, 400)}`);
      entry.wall_ms = Date.now() - t0;
    } catch (e) {
      entry.error = String(e.message ?? e).split("\n")[0];
      entry.wall_ms = Date.now() - t0;
      // What the page shows instead (for the report).
      const inspect = page.evaluate(async () => {
        const txt = (sel) => document.querySelector(sel)?.textContent?.trim() ?? null;
        const shown = (sel) => { const el = document.querySelector(sel); return el ? !el.hidden : null; };
        const t = performance.now();
        let health = null;
        try {
          const r = await fetch("/api/health", { cache: "no-store" });
          health = `${r.status} after ${(performance.now() - t).toFixed(0)} ms`;
        } catch (err) { health = `error ${err}`; }
        const nav = performance.getEntriesByType("navigation")[0];
        return { readyState: document.readyState, conn: txt("#conn-status"), boot: txt("#boot-message"),
          login: shown("#login-section"), bedView: shown("#bed-view"), stats: window.rehabConsole?.stats ?? null,
          probe: window.__rehabJoin ?? null, health,
          responseEnd_ms: nav ? nav.responseEnd : null, domContentLoaded_ms: nav ? nav.domContentLoadedEventEnd : null };
      }).catch((err) => ({ error: String(err).split("\n")[0] }));
      entry.page = await Promise.race([inspect, new Promise((r) => setTimeout(() => r({ error: "the page did not answer in 5 s" }), 5000))]);
    }
    // A page that does not even answer the test (its renderer starved on a loaded host) says
    // nothing of the console: that join is repeated (at most MAX_REPEATS times in the run).
    entry.disturbed = entry.page?.error === "the page did not answer in 5 s";
    console.log(`join ${String(n).padStart(2)}: ` + (entry.emg_ms !== undefined && entry.emg_ms !== null
      ? `first EMG point ${entry.emg_ms.toFixed(0)} ms after the navigation started` +
        (entry.sample_ms !== null && entry.sample_ms !== undefined ? `, first sample counted ${entry.sample_ms.toFixed(0)} ms` : "") +
        (entry.clicked_tile ? " (bed chosen on the overview)" : "")
      : `NO live data: ${entry.error}; the page: ${JSON.stringify(entry.page)}` +
        (entry.disturbed && repeats < MAX_REPEATS ? " (the browser itself was unresponsive: join repeated)" : "")));
    await Promise.race([page.close(), new Promise((r) => setTimeout(r, 10000))]);
    if (entry.disturbed && repeats < MAX_REPEATS) {
      repeats++;
      disturbed.push(entry);
      n--;
      continue;
    }
    joins.push(entry);
  }
  await context.close();
} catch (e) {
  console.log(`FAIL: ${e.stack ?? e}`);
  exitCode = 1;
} finally {
  await browser.close();
}
for (const j of joins) {
  if (j.emg_ms === undefined) j.emg_ms = null;
  if (j.sample_ms === undefined) j.sample_ms = null;
}
writeFileSync(resultFile, JSON.stringify({ joins, disturbed }, null, 1));
process.exit(exitCode);
