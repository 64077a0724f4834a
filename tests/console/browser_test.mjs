// The therapist console's page in Debian's chromium (headless, playwright-core), against a live
// session; started by browser_test.py, which owns the session and the console and checks the
// recording afterwards.
//
// usage: node browser_test.mjs --url URL --bed BED --therapist USER --observer USER --out DIR
//          [--clicks N] [--repetitions N] [--chromium PATH]
//   passwords in REHAB_CONSOLE_THERAPIST_PASSWORD and REHAB_CONSOLE_OBSERVER_PASSWORD.
// Prints "ok: ..." per check and "FAIL: ..." per failed check, writes OUT/browser_result.json and
// exits 1 when a check failed. Every wait is bounded.
//
// What the page received and when is taken from a probe the page cannot see: an init script wraps
// window.WebSocket before the page's own script runs, so each of the page's sockets gets a
// 'message' listener registered before the page's own handlers (the receipt time, performance.now(),
// is taken when the browser hands the frame to the page) and its send() is recorded; capture-phase
// listeners on window take the time of the pointer press / key press of every click and key.
// Beside the page, two viewers of the same bed tell the page's share of an E-stop's time from the
// console's and the browser's (printed, never asserted): a WebSocket client of this process (ws)
// and a bare WebSocket in chromium opened from a same-origin document holding nothing else.
import { chromium } from 'playwright-core';
import WebSocket from 'ws';
import fs from 'node:fs';
import path from 'node:path';

const args = {};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, '')] = process.argv[i + 1];
for (const k of ['url', 'bed', 'therapist', 'observer', 'out']) {
  if (!args[k]) { console.error(`usage: node browser_test.mjs --url URL --bed BED --therapist U --observer U --out DIR (missing --${k})`); process.exit(2); }
}
const URL_ = args.url;
const BED = args.bed;
const CLICKS = Number(args.clicks || 22);
const REPETITIONS = Number(args.repetitions || 0);
const OUT = args.out;
const PASSWORDS = { therapist: process.env.REHAB_CONSOLE_THERAPIST_PASSWORD, observer: process.env.REHAB_CONSOLE_OBSERVER_PASSWORD };
const SAFE_TIMEOUT_MS = 3000;   // a click that has not reached the safe state by then has failed
const TARGET_P99_MS = 100;

const failures = [];
const notes = [];
const result = { bed: BED, url: URL_, failures, notes, screenshots: [], faults: [] };
class Failure extends Error {}
const ok = (s) => console.log('ok: ' + s);
const note = (s) => { notes.push(s); console.log('note: ' + s); };
const failed = (s) => { failures.push(s); console.log('FAIL: ' + s); };
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const fmt = (x, d = 1) => (x === null || x === undefined || Number.isNaN(x) ? 'n/a' : Number(x).toFixed(d));

async function until(what, timeoutMs, fn, intervalMs = 25) {
  const end = Date.now() + timeoutMs;
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() >= end) throw new Failure(`timed out after ${(timeoutMs / 1000).toFixed(1)} s waiting for ${what}`);
    await sleep(intervalMs);
  }
}

function percentile(values, p) {  // nearest rank
  if (!values.length) return NaN;
  const s = [...values].sort((a, b) => a - b);
  return s[Math.max(0, Math.ceil((p / 100) * s.length) - 1)];
}

// --- the probe, installed in every page before its own scripts --------------------------------
function probe() {
  const P = (window.__probe = { rx: [], tx: [], marks: [], hello: null, sockets: 0, emgPoints: 0, emgFrames: 0, errors: [] });
  const KEEP = new Set(['rehab/stim/status', 'rehab/robot/status', 'rehab/session/state', 'rehab/safety/estop']);
  const trim = () => { if (P.rx.length > 30000) P.rx.splice(0, 10000); };
  const Native = window.WebSocket;
  class ProbedWebSocket extends Native {
    constructor(...a) {
      super(...a);
      P.sockets += 1;
      this.addEventListener('message', (ev) => {
        const t = performance.now();
        if (typeof ev.data !== 'string') return;
        let m;
        try { m = JSON.parse(ev.data); } catch (e) { P.errors.push('unparsable frame: ' + String(ev.data).slice(0, 80)); return; }
        if (m.type === 'sample' && KEEP.has(m.topic)) {
          const d = m.data || {};
          const e = { t, topic: m.topic, bed: m.bed, ts: d.source_timestamp_ns };
          if (m.topic === 'rehab/stim/status') {
            e.amps = (d.outputs || []).map((o) => o.amplitude);
            e.armed = d.armed; e.latched = d.estop_latched;
          } else if (m.topic === 'rehab/robot/status') {
            e.mode = d.mode; e.armed = d.armed; e.latched = d.estop_latched;
          } else if (m.topic === 'rehab/session/state') {
            e.phase = d.phase; e.aan = d.aan_state; e.rep = d.repetition; e.total = d.repetitions_total;
            e.pain_threshold = d.pain_threshold; e.estop = d.estop_engaged; e.reason = d.reason;
            e.stim_activation = d.stim_activation;
          } else {
            e.engaged = d.engaged; e.issuer = d.issuer;
          }
          P.rx.push(e); trim();
        } else if (m.type === 'emg') {
          P.emgFrames += 1;
          P.emgPoints += (m.samples && m.samples[0] ? m.samples[0].length : 0);
        } else if (m.type === 'answer' || m.type === 'error' || m.type === 'dropped') {
          P.rx.push({ t, topic: m.type, m }); trim();
        } else if (m.type === 'hello') {
          P.hello = m;
        }
      });
    }
    send(d) {
      let obj = null;
      try { obj = JSON.parse(d); } catch (e) { /* not JSON */ }
      P.tx.push({ t: performance.now(), obj });
      return super.send(d);
    }
  }
  window.WebSocket = ProbedWebSocket;
  for (const type of ['pointerdown', 'mousedown', 'click', 'keydown']) {
    window.addEventListener(type, (ev) => {
      const target = ev.target && ev.target.closest ? ev.target.closest('[id]') : null;
      P.marks.push({ type, t: performance.now(), target: target ? target.id : '', key: ev.key || '' });
    }, true);
  }
  // Long tasks of the page's main thread (a frame's receipt waits for them).
  P.longTasks = [];
  try {
    new PerformanceObserver((l) => { for (const e of l.getEntries()) { P.longTasks.push({ t: e.startTime, d: e.duration }); if (P.longTasks.length > 5000) P.longTasks.splice(0, 1000); } })
      .observe({ type: 'longtask', buffered: true });
  } catch (e) { P.longTasks = null; }
  P.wallOf = (t) => performance.timeOrigin + t;
  // Age at the page of the samples of a topic received since t: receipt (wall clock) - source stamp, ms.
  P.ages = (topic, t) => P.rx.filter((e) => e.topic === topic && e.t >= t && e.ts).map((e) => P.wallOf(e.t) - e.ts / 1e6);   // ms since the epoch of a performance.now() value
  P.latest = (topic) => { for (let i = P.rx.length - 1; i >= 0; i--) if (P.rx[i].topic === topic) return P.rx[i]; return null; };
  P.answer = (id) => { for (const e of P.rx) if (e.topic === 'answer' && e.m.id === id) return { t: e.t, ...e.m }; return null; };
  P.txAfter = (t, pred) => P.tx.filter((x) => x.t >= t && x.obj && pred(x.obj));
}

// --- page helpers --------------------------------------------------------------------------------
async function openPage(browser, who) {
  const context = await browser.newContext({ viewport: { width: 1600, height: 1000 } });
  await context.addInitScript(probe);
  const page = await context.newPage();
  page.on('dialog', (d) => d.accept());  // a confirmation a command may ask for
  page.on('pageerror', (e) => failed(`${who}'s page threw: ${e.message} (${(e.stack || '').split('\n').slice(1, 4).map((l) => l.trim()).join(' < ')})`));
  // (a 401 is the page asking /api/me before the log-in: expected)
  page.on('console', (m) => { if (m.type() === 'error' && !/status of 401/.test(m.text())) note(`${who}'s page console error: ${m.text()}`); });
  page.setDefaultTimeout(30000);  // a loaded host is slow, never this slow
  // Requests still open, for a page that does not finish loading.
  const pending = new Map();
  page.on('request', (r) => pending.set(r, Date.now()));
  page.on('requestfinished', (r) => pending.delete(r));
  page.on('requestfailed', (r) => { pending.delete(r); if (r.failure() && r.failure().errorText === 'net::ERR_ABORTED') return; note(`${who}'s page: request ${r.method()} ${r.url()} failed: ${r.failure() && r.failure().errorText}`); });
  const open = () => [...pending].map(([r, t]) => `${r.method()} ${r.url()} (${((Date.now() - t) / 1000).toFixed(1)} s)`).join(', ') || 'none';
  return { context, page, who, open };
}

const text = (page, sel) => page.evaluate((s) => { const e = document.querySelector(s); return e ? e.textContent.trim() : null; }, sel);
const exists = (page, sel) => page.evaluate((s) => !!document.querySelector(s), sel);
const now = (page) => page.evaluate(() => performance.now());
const latest = (page, topic) => page.evaluate((tp) => window.__probe.latest(tp), topic);
const state = (page) => latest(page, 'rehab/session/state');

async function login(p, role) {
  const { page } = p;
  const user = args[role];
  let res;
  try {
    res = await page.goto(URL_, { waitUntil: 'load' });
  } catch (e) {
    throw new Failure(`${p.who}: GET ${URL_}: the page did not load: ${e.message.split('\n')[0]}; requests still open: ${p.open()}`);
  }
  if (!res || res.status() !== 200) throw new Failure(`GET ${URL_}: HTTP ${res && res.status()}`);
  await until(`${p.who}: the log-in form (#login-form, #login-user, #login-password, #login-submit)`, 10000,
    () => page.evaluate(() => ['#login-form', '#login-user', '#login-password', '#login-submit']
      .every((s) => { const e = document.querySelector(s); return e && e.getClientRects().length > 0; })));
  await page.fill('#login-user', user);
  await page.fill('#login-password', PASSWORDS[role]);
  await page.click('#login-submit');
  try {
    await until(`${p.who}: #user-name '${user}' and #user-role '${role}' after log-in`, 10000,
      async () => (await text(page, '#user-name')) === user && (await text(page, '#user-role')) === role);
  } catch (e) {
    throw new Failure(`${e.message} (#user-name '${await text(page, '#user-name')}', #user-role '${await text(page, '#user-role')}', ` +
      `#login-error '${await text(page, '#login-error')}')`);
  }
  await until(`${p.who}: #conn-status 'connected'`, 10000, async () => (await text(page, '#conn-status')) === 'connected');
  const loginVisible = await page.evaluate(() => { const f = document.querySelector('#login-form'); return !!f && f.getClientRects().length > 0; });
  if (loginVisible) failed(`${p.who}: the log-in form is still shown after logging in`);
  ok(`${p.who}: logged in as ${user}: #user-name '${user}', #user-role '${role}', #conn-status 'connected'`);
  // The bed's view: the console of one bed shows it; otherwise its tile in the overview opens it.
  await until(`${p.who}: the overview tile .bed-tile[data-bed="${BED}"]`, 10000, () => exists(page, `.bed-tile[data-bed="${BED}"]`));
  let shown = false;
  try {
    await until('#bed-name', 3000, async () => ((await text(page, '#bed-name')) || '').includes(BED));
    shown = true;
  } catch (e) { /* not opened by itself */ }
  if (!shown) {
    await page.click(`.bed-tile[data-bed="${BED}"]`);
    await until(`${p.who}: #bed-name '${BED}' after clicking its tile`, 5000, async () => ((await text(page, '#bed-name')) || '').includes(BED));
  }
  ok(`${p.who}: the overview has the tile of ${BED}; #bed-view shows #bed-name '${await text(page, '#bed-name')}'${shown ? '' : ' (opened from its tile)'}`);
}

// A command sent through the page's controls: click `button`, take the command frame the page sent
// (`name`), wait for its answer (by id). Returns the answer.
async function viaButton(page, button, name, timeoutMs = 10000) {
  const t0 = await now(page);
  await page.click(button);
  const sent = await until(`the page to send command '${name}' after clicking ${button}`, 3000,
    () => page.evaluate(([t, n]) => { const x = window.__probe.txAfter(t, (o) => o.type === 'command' && o.command === n); return x.length ? x[0] : null; }, [t0, name]));
  const a = await until(`the answer to '${name}' (id ${sent.obj.id})`, timeoutMs,
    () => page.evaluate((id) => window.__probe.answer(id), sent.obj.id));
  return { sent: sent.obj, answer: a };
}

async function waitState(page, what, timeoutMs, pred) {
  return until(what, timeoutMs, async () => { const s = await state(page); return s && pred(s) ? s : null; }, 30);
}

// --- 1. log in and live data -----------------------------------------------------------------------
async function liveData(p) {
  const { page } = p;
  // A wrong password is refused on the page first.
  try {
    await page.goto(URL_, { waitUntil: 'load' });
  } catch (e) {
    throw new Failure(`therapist: GET ${URL_}: the page did not load: ${e.message.split('\n')[0]}; requests still open: ${p.open()}`);
  }
  await until('the log-in form', 10000, () => exists(page, '#login-form'));
  await page.fill('#login-user', args.therapist);
  await page.fill('#login-password', 'not-' + PASSWORDS.therapist);
  await page.click('#login-submit');
  try {
    await until('#login-error to say why a wrong password was refused', 5000, async () => ((await text(page, '#login-error')) || '').length > 0);
    if ((await text(page, '#user-name')) === args.therapist) failed('therapist: logged in with a wrong password');
    else ok(`therapist: a wrong password is refused: #login-error '${await text(page, '#login-error')}'`);
  } catch (e) { failed('therapist: ' + e.message); }

  await login(p, 'therapist');
  const hello = await page.evaluate(() => window.__probe.hello);
  if (!hello || hello.user !== args.therapist || hello.role !== 'therapist' || hello.can_command !== true) {
    failed(`therapist: hello ${JSON.stringify(hello)}: expected user ${args.therapist}, role therapist, can_command true`);
  }
  // EMG points arrive.
  const e0 = { dom: Number(await text(page, '#emg-points')), stats: await page.evaluate(() => window.rehabConsole.stats.emgPoints), t: Date.now() };
  await sleep(3000);
  const e1 = { dom: Number(await text(page, '#emg-points')), stats: await page.evaluate(() => window.rehabConsole.stats.emgPoints), t: Date.now() };
  const probePts = await page.evaluate(() => ({ points: window.__probe.emgPoints, frames: window.__probe.emgFrames }));
  result.emg = { dom_before: e0.dom, dom_after: e1.dom, stats_before: e0.stats, stats_after: e1.stats, seconds: (e1.t - e0.t) / 1000, probe: probePts };
  if (!Number.isInteger(e0.dom) || !Number.isInteger(e1.dom) || !(e1.dom > e0.dom)) {
    failed(`therapist: #emg-points did not grow over 3 s: '${e0.dom}' -> '${e1.dom}'`);
  } else {
    ok(`therapist: #emg-points ${e0.dom} -> ${e1.dom} in ${((e1.t - e0.t) / 1000).toFixed(1)} s ` +
      `(${((e1.dom - e0.dom) / ((e1.t - e0.t) / 1000)).toFixed(0)} points/s; rehabConsole.stats.emgPoints ${e0.stats} -> ${e1.stats}; ` +
      `${probePts.frames} emg frames, ${probePts.points} points per channel received)`);
  }
  // The session advances: phase, AAN state and repetition change on the page.
  const seen = { phase: [], aan: [], rep: [] };
  const push = (k, v) => { if (v !== null && v !== '' && seen[k][seen[k].length - 1] !== v) seen[k].push(v); };
  const distinct = (k) => new Set(seen[k]).size;
  try {
    await until('the page to show a repetition change and two AAN states and two phases', 120000, async () => {
      const v = await page.evaluate(() => ['#phase', '#aan-state', '#repetition'].map((s) => { const e = document.querySelector(s); return e ? e.textContent.trim() : null; }));
      push('phase', v[0]); push('aan', v[1]); push('rep', v[2]);
      const s = await state(page);
      if (s && s.phase === 'PHASE_FAULTED') await faultRecovery(page, s, 'while the session advances');
      return distinct('rep') >= 2 && distinct('aan') >= 2 && distinct('phase') >= 2;
    }, 100);
    ok(`therapist: the session advances on the page: #phase ${seen.phase.join(' → ')}; #aan-state ${seen.aan.join(' → ')}; #repetition ${seen.rep.join(' → ')}`);
  } catch (e) {
    failed(`therapist: ${e.message}: #phase ${seen.phase.join(' → ')}; #aan-state ${seen.aan.join(' → ')}; #repetition ${seen.rep.join(' → ')}`);
  }
  result.advance = seen;
  const rep = (await text(page, '#repetition')) || '';
  const m = rep.match(/^(\d+)\s*\/\s*(\d+)$/);
  if (!m) failed(`therapist: #repetition '${rep}' is not "i/n"`);
  else if (REPETITIONS && Number(m[2]) !== REPETITIONS) failed(`therapist: #repetition '${rep}': n is not the session's ${REPETITIONS}`);
  const st = await state(page);
  if (m && st && Number(m[1]) !== st.rep && Number(m[1]) !== st.rep - 1 && Number(m[1]) !== st.rep + 1) {
    failed(`therapist: #repetition '${rep}' far from the SessionState's repetition ${st.rep}`);
  }
  const fields = {};
  for (const id of ['#remaining', '#pain-value', '#pain-threshold-value', '#estop-state', '#robot-state']) fields[id] = await text(page, id);
  for (const id of ['#emg-plot', '#features', '#pain-plot', '#rules', '#kinematics-plot', '#stim-table', '#health-table', '#safety-log', '#audit-log', '#command-log', '#controls', '#estop-button']) {
    if (!(await exists(page, id))) failed(`therapist: ${id} is not in the page`);
  }
  ok(`therapist: ${Object.entries(fields).map(([k, v]) => `${k} '${v}'`).join(', ')}`);
  if (!/\d/.test(fields['#pain-value'] || '')) failed(`therapist: #pain-value '${fields['#pain-value']}' shows no pain estimate`);
  const shot = path.join(OUT, 'therapist_live.png');
  await page.screenshot({ path: shot, fullPage: true });
  result.screenshots.push(shot);
  ok(`therapist: screenshot ${shot}`);
}

// --- 3. the pain threshold ---------------------------------------------------------------------
async function painThreshold(p) {
  const { page } = p;
  const before = await waitState(page, 'a SessionState at the page', 5000, () => true);
  const old = before.pain_threshold;
  const value = Math.abs(old - 7.5) < 1e-9 ? 8.0 : 7.5;
  result.pain = { old };
  await page.fill('#pain-threshold-input', String(value));
  const { sent, answer } = await viaButton(page, '#pain-threshold-apply', 'set_pain_threshold');
  result.pain.sent = sent;
  result.pain.answer = answer;
  if (sent.bed !== BED || Math.abs(Number(sent.value) - value) > 1e-9) failed(`pain threshold: the page sent ${JSON.stringify(sent)}, expected bed ${BED} value ${value}`);
  if (answer.accepted !== true || answer.by !== 'coordinator') {
    failed(`pain threshold: answer ${JSON.stringify(answer)}: expected accepted true by coordinator`);
    return;
  }
  ok(`pain threshold: ${old} -> ${value} sent from #pain-threshold-input/#pain-threshold-apply (id ${sent.id}); answer by ${answer.by}: '${answer.text}'`);
  result.pain.new = value;
  try {
    await until(`#command-log .answer[data-id="${sent.id}"][data-accepted="true"]`, 5000, () => exists(page, `#command-log .answer[data-id="${sent.id}"][data-accepted="true"]`));
    ok(`pain threshold: #command-log shows the answer (data-id ${sent.id}, data-accepted true): '${await text(page, `#command-log .answer[data-id="${sent.id}"]`)}'`);
  } catch (e) { failed('pain threshold: ' + e.message + ` (#command-log: '${((await text(page, '#command-log')) || '').slice(0, 300)}')`); }
  try {
    const s = await waitState(page, `SessionState.pain_threshold ${value} in force`, 5000, (x) => Math.abs(x.pain_threshold - value) < 1e-9);
    ok(`pain threshold: SessionState.pain_threshold ${s.pain_threshold} in force`);
    await until(`#pain-threshold-value to show ${value}`, 3000, async () => Math.abs(parseFloat(await text(page, '#pain-threshold-value')) - value) < 1e-6);
    ok(`pain threshold: #pain-threshold-value '${await text(page, '#pain-threshold-value')}'`);
  } catch (e) { failed('pain threshold: ' + e.message); }
}

// The stimulation activation (the upper-limb paper's automatic/manual switch) from the page, and back.
async function stimActivation(p) {
  const { page } = p;
  result.activation = [];
  for (const [want, shown] of [['STIM_ACTIVATION_MANUAL', 'manual'], ['STIM_ACTIVATION_AUTOMATIC', 'automatic']]) {
    await page.selectOption('#stim-activation-select', want);
    const { sent, answer } = await viaButton(page, '#stim-activation-apply', 'set_stim_activation');
    result.activation.push({ sent, answer });
    if (sent.activation !== want) failed(`stimulation activation: the page sent ${JSON.stringify(sent)}, expected activation ${want}`);
    if (answer.accepted !== true || answer.by !== 'coordinator') {
      failed(`stimulation activation ${shown}: answer ${JSON.stringify(answer)}: expected accepted true by coordinator`);
      return;
    }
    const s = await waitState(page, `SessionState.stim_activation ${want} in force`, 5000, (x) => x.stim_activation === want);
    await until(`#stim-activation-inforce to show '${shown}'`, 3000, async () => (await text(page, '#stim-activation-inforce')) === shown);
    ok(`stimulation activation: ${want} from #stim-activation-select/#stim-activation-apply; answer '${answer.text}'; ` +
      `SessionState.stim_activation ${s.stim_activation}, #stim-activation-inforce '${await text(page, '#stim-activation-inforce')}'`);
  }
}

// --- 4. the observer -------------------------------------------------------------------------------
const COMMAND_SELECTORS = ['#controls', '#cmd-start', '#cmd-pause', '#cmd-resume', '#cmd-stop', '#cmd-calibrate', '#cmd-reset',
  '#cmd-release-estop', '#vt-input', '#tt-input', '#emg-scale-input', '#pain-threshold-input', '#vt-apply', '#tt-apply',
  '#emg-scale-apply', '#pain-threshold-apply', '#stim-mode-select', '#stim-mode-apply',
  '#stim-activation-select', '#stim-activation-apply', '#estop-button'];

async function observer(browser, therapistPage) {
  const p = await openPage(browser, 'observer');
  result.observer = {};
  try {
    await login(p, 'observer');
    const { page } = p;
    const hello = await page.evaluate(() => window.__probe.hello);
    if (!hello || hello.role !== 'observer' || hello.can_command !== false) failed(`observer: hello ${JSON.stringify(hello)}: expected role observer, can_command false`);
    const me = await page.evaluate(async () => { const r = await fetch('/api/me'); return { status: r.status, body: await r.json() }; });
    if (me.status !== 200 || me.body.role !== 'observer' || me.body.can_command !== false) failed(`observer: GET /api/me ${JSON.stringify(me)}: expected role observer, can_command false`);
    const e0 = Number(await text(page, '#emg-points'));
    await sleep(2000);
    const e1 = Number(await text(page, '#emg-points'));
    if (!(e1 > e0)) failed(`observer: #emg-points did not grow: ${e0} -> ${e1}`); else ok(`observer: live data: #emg-points ${e0} -> ${e1}`);
    const present = await page.evaluate((sels) => sels.filter((s) => document.querySelector(s)), COMMAND_SELECTORS);
    const buttons = await page.evaluate(() => [...document.querySelectorAll('button')].map((b) => b.id || b.textContent.trim()));
    result.observer.present = present;
    result.observer.buttons = buttons;
    if (present.length) failed(`observer: command elements in the DOM: ${present.join(' ')}`);
    else ok(`observer: no #controls and none of ${COMMAND_SELECTORS.length} command elements in the DOM (buttons present: ${buttons.join(', ') || 'none'})`);
    const shot = path.join(OUT, 'observer.png');
    await page.screenshot({ path: shot, fullPage: true });
    result.screenshots.push(shot);
    ok(`observer: screenshot ${shot}`);

    // A command forged on the observer's own connection.
    const threshold = (await state(therapistPage)).pain_threshold;
    const forged = Math.abs(threshold - 9.0) < 1e-9 ? 9.5 : 9.0;
    result.observer.forged_value = forged;
    const id = 900001;
    const t0 = await now(page);
    await page.evaluate(([i, b, v]) => window.rehabConsole.send({ type: 'command', id: i, bed: b, command: 'set_pain_threshold', value: v }), [id, BED, forged]);
    const sent = await page.evaluate((t) => window.__probe.txAfter(t, (o) => o.type === 'command'), t0);
    if (!sent.length) failed('observer: window.rehabConsole.send put no command frame on the socket');
    const a = await until(`the answer to the observer's forged command (id ${id})`, 5000, () => page.evaluate((i) => window.__probe.answer(i), id));
    result.observer.answer = a;
    if (a.accepted !== false || a.by !== 'console') failed(`observer: forged set_pain_threshold answered ${JSON.stringify(a)}: expected accepted false by console`);
    else ok(`observer: forged set_pain_threshold ${forged} refused by the console: '${a.text}'`);
    // An emergency stop forged the same way: an observer is read-only.
    const sid = 900002;
    const ts0 = await now(therapistPage);
    await page.evaluate(([i, b]) => window.rehabConsole.send({ type: 'estop', id: i, bed: b }), [sid, BED]);
    const sa = await until(`the answer to the observer's forged estop (id ${sid})`, 5000, () => page.evaluate((i) => window.__probe.answer(i), sid));
    result.observer.estop_answer = sa;
    if (sa.accepted !== false || sa.by !== 'console') failed(`observer: forged estop answered ${JSON.stringify(sa)}: expected accepted false by console`);
    else ok(`observer: forged estop refused by the console: '${sa.text}'`);
    await sleep(2000);
    const st = await state(therapistPage);
    const so = await state(page);
    if (Math.abs(st.pain_threshold - threshold) > 1e-9 || (so && Math.abs(so.pain_threshold - threshold) > 1e-9)) {
      failed(`observer: the pain threshold changed after the forged command: ${threshold} -> ${st.pain_threshold} (observer's page: ${so && so.pain_threshold})`);
    } else ok(`observer: 2 s later SessionState.pain_threshold is still ${st.pain_threshold} (both pages)`);
    const stops = await therapistPage.evaluate((t) => window.__probe.rx.filter((e) => e.topic === 'rehab/safety/estop' && e.t >= t && e.engaged), ts0);
    if (stops.length || st.phase === 'PHASE_ESTOPPED') {
      failed(`observer: the session was emergency-stopped after the observer's forged estop (${stops.length} EmergencyStop samples, phase ${st.phase})`);
      await recover(therapistPage, 'after the observer\'s estop');
    }
  } catch (e) {
    failed('observer: ' + e.message);
  } finally {
    await p.context.close();
  }
}

// --- a reference viewer outside the browser ------------------------------------------------------------
// A second connection of the therapist from this process (ws, not a browser), watching the same
// bed: when it gets the safe statuses tells the console's part of a click's time from the
// browser's. Diagnostic only: nothing is asserted on it.
const reference = { rx: [], error: null, ws: null };
async function startReference() {
  try {
    const r = await fetch(new URL('api/login', URL_), { method: 'POST', headers: { 'content-type': 'application/json' },
      body: JSON.stringify({ user: args.therapist, password: PASSWORDS.therapist }) });
    const { token } = await r.json();
    const ws = (reference.ws = new WebSocket(URL_.replace(/^http/, 'ws') + 'ws?token=' + encodeURIComponent(token), 'rehab.console.v1'));
    ws.on('open', () => ws.send(JSON.stringify({ type: 'watch', bed: BED })));
    ws.on('error', (e) => { reference.error = e.message; });
    ws.on('message', (d) => {
      const wall = performance.timeOrigin + performance.now();
      const m = JSON.parse(d.toString());
      if (m.type !== 'sample' || (m.topic !== 'rehab/stim/status' && m.topic !== 'rehab/robot/status')) return;
      const e = { wall, topic: m.topic, ts: m.data.source_timestamp_ns };
      if (m.topic === 'rehab/stim/status') e.zero = (m.data.outputs || []).length > 0 && m.data.outputs.every((o) => o.amplitude === 0);
      else e.safe = m.data.mode === 'ROBOT_SAFE';
      reference.rx.push(e);
      if (reference.rx.length > 20000) reference.rx.splice(0, 5000);
    });
    await until('the reference viewer to receive statuses', 15000, () => reference.rx.length > 0);
  } catch (e) { reference.error = e.message; note(`reference viewer: ${e.message}`); }
}
function referenceSafe(wallMs) {
  const ns = wallMs * 1e6;
  const stim = reference.rx.find((e) => e.topic === 'rehab/stim/status' && e.ts >= ns && e.zero);
  const robot = reference.rx.find((e) => e.topic === 'rehab/robot/status' && e.ts >= ns && e.safe);
  if (!stim || !robot) return null;
  return { safe_ms: Math.max(stim.wall, robot.wall) - wallMs, age_ms: Math.max(stim.wall - stim.ts / 1e6, robot.wall - robot.ts / 1e6) };
}

// Starts counting a page's main-thread time (CDP Performance domain); the function returned stops
// and gives the percentages of wall time busy in tasks, script, layout and style since the start.
async function mainThreadMeter(page) {
  try {
    const cdp = await page.context().newCDPSession(page);
    await cdp.send('Performance.enable', { timeDomain: 'threadTicks' });
    const read = async () => Object.fromEntries((await cdp.send('Performance.getMetrics')).metrics.map((m) => [m.name, m.value]));
    const a = await read();
    const t0 = Date.now();
    return async () => {
      try {
        const b = await read();
        const seconds = (Date.now() - t0) / 1000;
        const pct = (k) => (100 * ((b[k] || 0) - (a[k] || 0))) / seconds;
        await cdp.detach();
        return { seconds, busy_pct: pct('TaskDuration'), script_pct: pct('ScriptDuration'), layout_pct: pct('LayoutDuration'),
          style_pct: pct('RecalcStyleDuration') };
      } catch (e) { return null; }
    };
  } catch (e) { note(`main-thread meter: ${e.message.split('\n')[0]}`); return null; }
}

// The same in chromium without the console's page: a WebSocket opened from a same-origin document
// holding nothing else (/api/health); tells the page's own cost from the browser's.
const bare = { page: null, context: null };
async function startBare(browser) {
  try {
    bare.context = await browser.newContext();
    bare.page = await bare.context.newPage();
    await bare.page.goto(new URL('api/health', URL_).href);
    await bare.page.evaluate(async ([user, password, bed]) => {
      const r = await fetch('/api/login', { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ user, password }) });
      const { token } = await r.json();
      const B = (window.__bare = { rx: [] });
      const ws = new WebSocket(location.origin.replace(/^http/, 'ws') + '/ws?token=' + encodeURIComponent(token), 'rehab.console.v1');
      ws.onopen = () => ws.send(JSON.stringify({ type: 'watch', bed }));
      ws.onmessage = (ev) => {
        const wall = performance.timeOrigin + performance.now();
        const m = JSON.parse(ev.data);
        if (m.type !== 'sample' || (m.topic !== 'rehab/stim/status' && m.topic !== 'rehab/robot/status')) return;
        const e = { wall, topic: m.topic, ts: m.data.source_timestamp_ns };
        if (m.topic === 'rehab/stim/status') e.zero = (m.data.outputs || []).length > 0 && m.data.outputs.every((o) => o.amplitude === 0);
        else e.safe = m.data.mode === 'ROBOT_SAFE';
        B.rx.push(e);
        if (B.rx.length > 20000) B.rx.splice(0, 5000);
      };
      B.safe = (wallMs) => {
        const ns = wallMs * 1e6;
        const stim = B.rx.find((e) => e.topic === 'rehab/stim/status' && e.ts >= ns && e.zero);
        const robot = B.rx.find((e) => e.topic === 'rehab/robot/status' && e.ts >= ns && e.safe);
        return stim && robot ? { safe_ms: Math.max(stim.wall, robot.wall) - wallMs } : null;
      };
      B.ages = () => B.rx.map((e) => e.wall - e.ts / 1e6);
    }, [args.therapist, PASSWORDS.therapist, BED]);
    await until('the bare chromium viewer to receive statuses', 15000, () => bare.page.evaluate(() => window.__bare.rx.length > 0));
  } catch (e) { note(`bare chromium viewer: ${e.message.split('\n')[0]}`); bare.page = null; }
}
const bareSafe = (wallMs) => (bare.page ? bare.page.evaluate((w) => window.__bare.safe(w), wallMs).catch(() => null) : null);

// --- 2. the E-stop button ----------------------------------------------------------------------------
// From the latch back to a running repetition, through the page's controls: release the stop
// (coordinator), wait for both bridges to report it released, reset the session's latch, resume.
async function recover(page, when) {
  const t0 = await now(page);
  const rel = await viaButton(page, '#cmd-release-estop', 'release_estop');
  if (rel.answer.accepted !== true) throw new Failure(`release_estop ${when}: ${JSON.stringify(rel.answer)}`);
  await until(`both bridges to report the stop released ${when}`, 5000, () => page.evaluate((t) => {
    const P = window.__probe;
    const s = P.rx.filter((e) => e.t >= t && e.topic === 'rehab/stim/status');
    const r = P.rx.filter((e) => e.t >= t && e.topic === 'rehab/robot/status');
    return s.length && r.length && s[s.length - 1].latched === false && r[r.length - 1].latched === false;
  }, t0));
  let reset = await viaButton(page, '#cmd-reset', 'reset');
  if (reset.answer.accepted !== true && /still reported/.test(reset.answer.text || '')) {
    // The coordinator had not yet taken the bridges' release the page has already shown.
    note(`reset ${when} refused ('${reset.answer.text}'); clicked again 0.3 s later`);
    await sleep(300);
    reset = await viaButton(page, '#cmd-reset', 'reset');
  }
  if (reset.answer.accepted !== true) throw new Failure(`reset ${when}: ${JSON.stringify(reset.answer)}`);
  await waitState(page, `phase PHASE_PAUSED after the reset ${when}`, 5000, (s) => s.phase === 'PHASE_PAUSED');
  const res = await viaButton(page, '#cmd-resume', 'resume');
  if (res.answer.accepted !== true) throw new Failure(`resume ${when}: ${JSON.stringify(res.answer)}`);
}

// Back to a running repetition from whatever a fault left (the watchdog on a stalled host): the
// page's controls as a therapist would use them, driven by the phase the page receives. Bounded.
async function backToRunning(page, when) {
  const end = Date.now() + 60000;
  const actions = [];
  while (Date.now() < end) {
    const s = await state(page);
    if (s && s.phase === 'PHASE_RUNNING') return actions;
    let a = null;
    if (s && (s.phase === 'PHASE_FAULTED' || s.phase === 'PHASE_ESTOPPED')) {
      const stim = await latest(page, 'rehab/stim/status');
      const robot = await latest(page, 'rehab/robot/status');
      if ((stim && stim.latched) || (robot && robot.latched)) a = await viaButton(page, '#cmd-release-estop', 'release_estop');
      else a = await viaButton(page, '#cmd-reset', 'reset');
    } else if (s && s.phase === 'PHASE_PAUSED') {
      a = await viaButton(page, '#cmd-resume', 'resume');
    }
    if (a) {
      actions.push(`${a.sent.command}: ${a.answer.accepted ? 'accepted' : 'refused'} '${a.answer.text}'`);
      await sleep(a.answer.accepted ? 300 : 1000);
    } else await sleep(200);
  }
  throw new Failure(`the session was not running again within 60 s ${when} (phase ${(await state(page) || {}).phase}; ${actions.join('; ')})`);
}

const faultedSince = (page, t) => page.evaluate((t0) => window.__probe.rx.find((e) => e.t >= t0 && e.topic === 'rehab/session/state' && e.phase === 'PHASE_FAULTED') || null, t);

async function faultRecovery(page, fault, when) {
  result.faults.push({ when, reason: fault.reason });
  if (result.faults.length > 5) throw new Failure(`the session faulted ${result.faults.length} times; the last ${when}: '${fault.reason}'`);
  note(`the session faulted ${when}: '${fault.reason}'; reset and resumed from the page`);
  const actions = await backToRunning(page, when);
  note(`  ${actions.join('; ')}`);
}

// The session running a repetition.
async function running(page, when) {
  const s = await waitState(page, `phase PHASE_RUNNING ${when}`, 40000, (x) => ['PHASE_RUNNING', 'PHASE_FAULTED'].includes(x.phase));
  if (s.phase === 'PHASE_RUNNING') return s;
  await faultRecovery(page, s, when);
  return state(page);
}

// One E-stop by `act` (a click or a key); returns its figures.
async function oneStop(page, label, act) {
  const st = await running(page, `before ${label}`);
  // Preferably while the stimulator is on (FES Auto comes t_T = 2 s into the repetition).
  let fes = false;
  try {
    // (from the ws client when it runs: the page's own view may lag)
    await until('FES on', 6000, async () => {
      const ref = reference.rx.filter((x) => x.topic === 'rehab/stim/status').pop();
      if (ref) return ref.zero === false;
      const s = await latest(page, 'rehab/stim/status'); return s && s.amps.some((a) => a > 0);
    }, 30);
    fes = true;
  } catch (e) { /* clicked without FES */ }
  // How far behind the page is before the click: the age of the statuses it got in the last 2 s.
  const lagBefore = await page.evaluate(() => { const a = window.__probe.ages('rehab/stim/status', performance.now() - 2000).sort((x, y) => x - y); return a.length ? a[Math.floor(a.length / 2)] : null; });
  const mark0 = await now(page);
  await act();
  const r = await page.evaluate(async ([m0, timeoutMs]) => {
    const P = window.__probe;
    const press = P.marks.find((x) => x.t >= m0 && (x.target === 'estop-button' || x.type === 'keydown') && x.type !== 'click') ||
      P.marks.find((x) => x.t >= m0 && x.target === 'estop-button');
    if (!press) return { error: 'no pointer or key press recorded on the page' };
    const tc = press.t;
    const wallNs = P.wallOf(tc) * 1e6;
    const end = performance.now() + timeoutMs;
    let stim = null, robot = null;
    while (performance.now() < end) {
      if (!stim) stim = P.rx.find((e) => e.t >= tc && e.topic === 'rehab/stim/status' && e.ts >= wallNs && e.amps.length > 0 && e.amps.every((a) => a === 0)) || null;
      if (!robot) robot = P.rx.find((e) => e.t >= tc && e.topic === 'rehab/robot/status' && e.ts >= wallNs && e.mode === 'ROBOT_SAFE') || null;
      if (stim && robot) break;
      await new Promise((res) => setTimeout(res, 5));
    }
    const sent = P.tx.find((x) => x.t >= tc && x.obj && x.obj.type === 'estop') || null;
    let answer = null;
    if (sent) {
      const a = P.rx.find((e) => e.topic === 'answer' && e.m.id === sent.obj.id);
      answer = a ? { t: a.t, ...a.m } : null;
    }
    const until = Math.max(stim ? stim.t : tc, robot ? robot.t : tc);
    const longTasks = P.longTasks ? P.longTasks.filter((x) => x.t + x.d >= tc && x.t <= until).map((x) => Math.round(x.d)) : null;
    return { press: press.type, key: press.key, tc, wallMs: P.wallOf(tc), dateDriftMs: Date.now() - P.wallOf(performance.now()), stim, robot, sent, answer,
      longTasks, stimWall: stim ? P.wallOf(stim.t) : null, robotWall: robot ? P.wallOf(robot.t) : null };
  }, [mark0, SAFE_TIMEOUT_MS]);
  if (r.error) throw new Failure(`${label}: ${r.error}`);
  const fig = { label, fes, press: r.press, estop_id: r.sent && r.sent.obj.id };
  if (!r.sent) throw new Failure(`${label}: the page sent no estop frame`);
  fig.send_ms = r.sent.t - r.tc;
  if (r.sent.obj.bed !== BED) failed(`${label}: the estop frame names bed ${r.sent.obj.bed}, expected ${BED}`);
  if (!r.stim || !r.robot) {
    await sleep(500);
    const ref = referenceSafe(r.wallMs);
    const bw = await bareSafe(r.wallMs);
    throw new Failure(`${label}: not safe within ${SAFE_TIMEOUT_MS} ms of the click: ` +
      `${r.stim ? '' : 'no stimulator status with every channel at 0 stamped after it; '}` +
      `${r.robot ? '' : 'no robot status ROBOT_SAFE stamped after it; '}answer ${JSON.stringify(r.answer)}; ` +
      `the page's statuses were ${fmt(lagBefore)} ms old before the click; the ws client had both safe statuses ` +
      `${ref ? fmt(ref.safe_ms) + ' ms' : 'not'} after the click, the bare chromium viewer ${bw ? fmt(bw.safe_ms) + ' ms' : 'not'}`);
  }
  fig.stim_ms = r.stim.t - r.tc;
  fig.robot_ms = r.robot.t - r.tc;
  fig.safe_ms = Math.max(fig.stim_ms, fig.robot_ms);
  fig.stim_stamp_ms = r.stim.ts / 1e6 - r.wallMs;    // the bridge's own stamp, after the click
  fig.robot_stamp_ms = r.robot.ts / 1e6 - r.wallMs;
  fig.latched = { stim: r.stim.latched, robot: r.robot.latched };
  fig.answer_ms = r.answer ? r.answer.t - r.tc : null;
  fig.answer_by = r.answer ? r.answer.by : null;           // the console's confirmation, not thinned
  fig.stim_age_ms = r.stimWall - r.stim.ts / 1e6;                 // the sample's age when the page got it
  fig.robot_age_ms = r.robotWall - r.robot.ts / 1e6;
  fig.long_tasks_ms = r.longTasks;
  await sleep(100);
  fig.reference = referenceSafe(r.wallMs);
  fig.bare = await bareSafe(r.wallMs);
  fig.click_wall_ms = r.wallMs;
  fig.page_lag_before_ms = lagBefore;
  fig.clock_drift_ms = r.dateDriftMs;
  // docs/console.md: "always accepted from a therapist; the answer comes once the console has
  // written it"; `by` is one of console, coordinator, bridges.
  if (!r.answer || r.answer.accepted !== true || !['console', 'bridges'].includes(r.answer.by)) {
    failed(`${label}: the estop's answer ${JSON.stringify(r.answer)}: expected accepted true (by console or bridges)`);
  }
  await waitState(page, `phase PHASE_ESTOPPED after ${label}`, 3000, (s) => s.phase === 'PHASE_ESTOPPED' && s.estop === true);
  fig.estop_state = await text(page, '#estop-state');
  fig.phase_dom = await text(page, '#phase');
  fig.repetition = st.rep;
  return fig;
}

async function estops(p) {
  const { page } = p;
  await startReference();
  await startBare(p.context.browser());
  const e = (result.estop = { clicks: [], keys: [], target_p99_ms: TARGET_P99_MS });
  // What each page's main thread costs while the clicks run (Chromium's own counters, over the same
  // seconds, for the console's page and the bare viewer): a frame's receipt waits for that work.
  const costs = await Promise.all([mainThreadMeter(page), bare.page ? mainThreadMeter(bare.page) : null]);
  // One stop, then back to a running repetition through the page's controls; a fault on the way
  // (a stalled host) is reset and resumed and reported (browser_test.py checks the evidence).
  const cycle = async (label, act) => {
    const t0 = await now(page);
    let f = null;
    try {
      f = await oneStop(page, label, act);
    } catch (err) {
      failed(`${label}: ${err.message}`);
      if (!(err instanceof Failure && /not safe within|PHASE_ESTOPPED/.test(err.message))) return { f: null, stop: true };
    }
    try {
      await recover(page, `after ${label}`);
    } catch (err) {
      const fault = await faultedSince(page, t0);
      if (!fault) { failed(`${label}: ${err.message}`); return { f, stop: true }; }
      await faultRecovery(page, fault, `after ${label}`);
    }
    return { f, stop: false };
  };
  let broken = false;
  for (let i = 1; i <= CLICKS; i++) {
    // REHAB_CONSOLE_CLICK=dom: the button's click() from the page's own script instead of a
    // pointer press through the browser's input path (a diagnostic of where the time goes).
    // REHAB_CONSOLE_TRACE=FILE: a Chromium performance trace of clicks 3 to 5 (a diagnostic).
    const trace = process.env.REHAB_CONSOLE_TRACE && (i === 3 || i === 5) ? await page.context().newCDPSession(page) : null;
    let traceDone = null;
    if (trace && i === 3) {
      globalThis.__traceSession = trace;
      await trace.send('Tracing.start', { categories: 'devtools.timeline,disabled-by-default-devtools.timeline,toplevel,v8.execute,blink.user_timing', transferMode: 'ReturnAsStream' });
    }
    const { f, stop } = await cycle(`E-stop click ${i}`, () => process.env.REHAB_CONSOLE_CLICK === 'dom'
      ? page.evaluate(() => document.getElementById('estop-button').click()) : page.click('#estop-button'));
    if (trace && i === 5 && globalThis.__traceSession) {
      const ts = globalThis.__traceSession;
      traceDone = new Promise((res) => ts.once('Tracing.tracingComplete', res));
      await ts.send('Tracing.end');
      const { stream } = await traceDone;
      let data = '';
      for (;;) { const r = await ts.send('IO.read', { handle: stream }); data += r.base64Encoded ? Buffer.from(r.data, 'base64').toString() : r.data; if (r.eof) break; }
      await ts.send('IO.close', { handle: stream });
      (await import('node:fs')).writeFileSync(process.env.REHAB_CONSOLE_TRACE, data);
      note(`trace of E-stop clicks 3 to 5 in ${process.env.REHAB_CONSOLE_TRACE}`);
    }
    if (f) {
      e.clicks.push(f);
      console.log(`  click ${String(i).padStart(2)}: safe at the page ${fmt(f.safe_ms)} ms (stimulator 0 ${fmt(f.stim_ms)}, robot SAFE ${fmt(f.robot_ms)}; ` +
        `click → estop frame ${fmt(f.send_ms, 2)}; bridges' stamps +${fmt(f.stim_stamp_ms)} / +${fmt(f.robot_stamp_ms)}; ages at the page ${fmt(f.stim_age_ms)} / ${fmt(f.robot_age_ms)}; ` +
        `answer '${f.answer_by}' at ${fmt(f.answer_ms)}; reference viewer safe at ${fmt(f.reference && f.reference.safe_ms)}, bare chromium viewer at ${fmt(f.bare && f.bare.safe_ms)}; the page's statuses ${fmt(f.page_lag_before_ms)} ms old before the click; long tasks [${(f.long_tasks_ms || []).join(', ')}] ms; FES ${f.fes ? 'on' : 'off'})`);
    }
    if (stop) { broken = true; break; }
  }
  const safe = e.clicks.map((f) => f.safe_ms);
  const p50 = percentile(safe, 50), p99 = percentile(safe, 99);
  Object.assign(e, {
    n: safe.length, p50_ms: p50, p99_ms: p99, max_ms: Math.max(...safe),
    stim_p50_ms: percentile(e.clicks.map((f) => f.stim_ms), 50), robot_p50_ms: percentile(e.clicks.map((f) => f.robot_ms), 50),
    send_p50_ms: percentile(e.clicks.map((f) => f.send_ms), 50),
    stamp_p50_ms: percentile(e.clicks.map((f) => Math.max(f.stim_stamp_ms, f.robot_stamp_ms)), 50),
    during_fes: e.clicks.filter((f) => f.fes).length,
    answer_p50_ms: percentile(e.clicks.filter((f) => f.answer_ms !== null).map((f) => f.answer_ms), 50),
    age_p50_ms: percentile(e.clicks.map((f) => Math.max(f.stim_age_ms, f.robot_age_ms)), 50),
    with_long_tasks: e.clicks.filter((f) => f.long_tasks_ms && f.long_tasks_ms.length).length,
    reference_p50_ms: percentile(e.clicks.filter((f) => f.reference).map((f) => f.reference.safe_ms), 50),
    reference_p99_ms: percentile(e.clicks.filter((f) => f.reference).map((f) => f.reference.safe_ms), 99),
    bare_p50_ms: percentile(e.clicks.filter((f) => f.bare).map((f) => f.bare.safe_ms), 50),
    bare_p99_ms: percentile(e.clicks.filter((f) => f.bare).map((f) => f.bare.safe_ms), 99),
  });
  const [pageCost, bareCost] = await Promise.all(costs.map((m) => (m ? m() : null)));
  e.main_thread = { page: pageCost, bare: bareCost };
  if (pageCost) {
    note(`the page's main thread during the clicks: busy ${fmt(pageCost.busy_pct)} % of ${fmt(pageCost.seconds)} s ` +
      `(script ${fmt(pageCost.script_pct)} %, layout ${fmt(pageCost.layout_pct)} %, style ${fmt(pageCost.style_pct)} %)` +
      (bareCost ? `; the bare viewer's ${fmt(bareCost.busy_pct)} % (script ${fmt(bareCost.script_pct)} %): ` +
        `the page costs ${fmt(pageCost.busy_pct / Math.max(bareCost.busy_pct, 0.01), 2)}× the bare viewer` : ''));
  }
  // Outside the stops: how old the status samples are when the page gets them while the session runs.
  e.running_age = await page.evaluate(() => {
    const P = window.__probe;
    const q = (topic) => { const a = P.ages(topic, 0).sort((x, y) => x - y); return a.length ? { n: a.length, p50: a[Math.floor(a.length / 2)], p99: a[Math.ceil(a.length * 0.99) - 1] } : null; };
    return { stim: q('rehab/stim/status'), robot: q('rehab/robot/status'), state: q('rehab/session/state') };
  });
  e.summary = `E-stop click → stimulator every channel 0 and robot ROBOT_SAFE received by the page: n=${e.n}, ` +
    `p50 ${fmt(p50)} ms, p99 ${fmt(p99)} ms, max ${fmt(e.max_ms)} ms (target ≤ ${TARGET_P99_MS} ms at p99: ${p99 <= TARGET_P99_MS ? 'met' : 'NOT met'}); ` +
    `click → estop frame p50 ${fmt(e.send_p50_ms, 2)} ms, bridges' stamps p50 +${fmt(e.stamp_p50_ms)} ms after the click, ` +
    `the safe samples' age at the page p50 ${fmt(e.age_p50_ms)} ms, the console's estop answer at the page p50 ${fmt(e.answer_p50_ms)} ms; ` +
    `${e.during_fes} of ${e.n} clicks during FES, ${e.with_long_tasks} with a long task of the page in the window; ` +
    `other viewers had both safe statuses after the click: a ws client outside the browser p50 ${fmt(e.reference_p50_ms)} / p99 ${fmt(e.reference_p99_ms)} ms, ` +
    `a bare WebSocket in chromium (no console page) p50 ${fmt(e.bare_p50_ms)} / p99 ${fmt(e.bare_p99_ms)} ms`;
  if (e.n < CLICKS) failed(`only ${e.n} of ${CLICKS} E-stop clicks measured; ${e.summary}`);
  else if (e.n < 20) note(`${e.summary} (fewer than 20 clicks: p99 is the maximum of a small sample)`);
  else ok(e.summary);
  const refAges = reference.rx.filter((x) => x.topic === 'rehab/stim/status' || x.topic === 'rehab/robot/status').map((x) => x.wall - x.ts / 1e6);
  e.running_age.reference = refAges.length ? { n: refAges.length, p50: percentile(refAges, 50), p99: percentile(refAges, 99) } : null;
  if (bare.page) {
    const a = await bare.page.evaluate(() => window.__bare.ages());
    e.running_age.bare = a.length ? { n: a.length, p50: percentile(a, 50), p99: percentile(a, 99) } : null;
  }
  const ra = e.running_age;
  const ageText = (x) => (x ? `p50 ${fmt(x.p50)} / p99 ${fmt(x.p99)} ms (n=${x.n})` : 'none');
  console.log(`  while the session ran: the age at the page of rehab/stim/status ${ageText(ra.stim)}, rehab/robot/status ${ageText(ra.robot)}, rehab/session/state ${ageText(ra.state)}; both statuses at the ws client ${ageText(ra.reference)}, at the bare chromium viewer ${ageText(ra.bare)} (docs/console.md: a periodic sample is never older than 33 ms when sent)`);
  // The first safe status may be the coordinator's doing (it reacts to the) before the bridge's own latch; the robot's ROBOT_SAFE is the latch's.
  // E-stop too, and commands both safe) before the bridges' own latch: either is the safe state.
  const latched = { stim: e.clicks.filter((f) => f.latched.stim === true).length, robot: e.clicks.filter((f) => f.latched.robot === true).length };
  e.latched = latched;
  console.log(`  the first safe statuses after a click carried estop_latched: stimulator ${latched.stim} of ${e.n}, robot ${latched.robot} of ${e.n} (the others: the coordinator's safe commands, before the bridges' latch)`);
  // The keyboard: Escape and Space engage the stop as well (not in the figures above).
  if (broken) { failed('the E-stop cycles ended early (above); the keyboard stops were not tried'); return; }
  for (const key of ['Escape', 'Space']) {
    await page.evaluate(() => { if (document.activeElement) document.activeElement.blur(); });
    const { f, stop } = await cycle(`E-stop key ${key}`, () => page.keyboard.press(key));
    if (f) { e.keys.push(f); ok(`E-stop by the ${key} key: safe at the page ${fmt(f.safe_ms)} ms after the key press`); }
    if (stop) break;
  }
}

// --- main ----------------------------------------------------------------------------------------------
const browser = await chromium.launch({ executablePath: args.chromium || '/usr/bin/chromium', headless: true });
console.log(`chromium ${browser.version()} (headless), ${URL_}, bed ${BED}`);
let therapist = null;
try {
  therapist = await openPage(browser, 'therapist');
  try { await liveData(therapist); } catch (e) { failed('live data: ' + e.message.split('\n')[0]); throw new Failure(e.message); }
  try { await painThreshold(therapist); } catch (e) { failed('pain threshold: ' + e.message); }
  try { await stimActivation(therapist); } catch (e) { failed('stimulation activation: ' + e.message); }
  await observer(browser, therapist.page);
  try { await estops(therapist); } catch (e) { failed('E-stop: ' + e.message); }
  const shot = path.join(OUT, 'therapist_end.png');
  await therapist.page.screenshot({ path: shot, fullPage: true });
  result.screenshots.push(shot);
  ok(`therapist: screenshot ${shot}`);
  const dropped = await therapist.page.evaluate(() => window.__probe.rx.filter((x) => x.topic === 'dropped').map((x) => x.m));
  result.dropped = dropped;
  if (dropped.length) note(`the therapist's connection dropped display messages: ${JSON.stringify(dropped.slice(-3))}`);
  const errs = await therapist.page.evaluate(() => window.__probe.rx.filter((x) => x.topic === 'error').map((x) => x.m.text));
  if (errs.length) failed(`the console sent ${errs.length} error frames to the page: ${errs.slice(0, 3).join('; ')}`);
} catch (e) {
  if (!(e instanceof Failure)) failed('unexpected: ' + (e.stack || e.message));
  if (therapist) {
    const shot = path.join(OUT, 'therapist_failure.png');
    try { await therapist.page.screenshot({ path: shot, fullPage: true }); result.screenshots.push(shot); } catch (e2) { /* gone */ }
  }
} finally {
  if (reference.ws) reference.ws.terminate();
  if (bare.context) await bare.context.close().catch(() => {});
  fs.writeFileSync(path.join(OUT, 'browser_result.json'), JSON.stringify(result, null, 1));
  await browser.close();
}
console.log(failures.length ? `${failures.length} browser check(s) failed` : 'ok: every browser check passed');
process.exit(failures.length ? 1 : 0);
