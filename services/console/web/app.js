/* Hybrid Rehab therapist console: the page.
 *
 * Talks the protocol of docs/console.md: GET /api/me, POST /api/login, POST /api/logout, and the
 * WebSocket /ws (subprotocol rehab.console.v1). Plots with uPlot (global `uPlot`, loaded from
 * /vendor/uplot/). Plain script, no build step; nothing is fetched from anywhere else.
 *
 * Data flow: the socket's message handler parses each frame once and only updates plain data
 * (rings of numbers, the latest sample of each topic, queues of log rows) and marks what changed.
 * Every DOM and plot update happens in one render, in an animation frame, at most 10 times per
 * second, for the parts marked as changed. The render writes the DOM without reading layout.
 */
(function () {
  'use strict';

  // ---------------------------------------------------------------------------------------------
  // Constants
  // ---------------------------------------------------------------------------------------------
  const SUBPROTOCOL = 'rehab.console.v1';
  const LOG_CAP = 300;               // rows of the safety log, audit trail and command log
  const OUTCOME_CAP = 200;
  const EMG_WINDOW_S = 5;
  const EMG_CAP = 2000;              // points per channel (250/s x 5 s = 1250, with margin)
  const EMG_MAX_CHANNELS = 8;        // EmgFrame.channel_count is 1..8
  const PAIN_WINDOW_S = 60;
  const PAIN_CAP = 2400;             // 30/s x 60 s = 1800, with margin
  const KIN_WINDOW_S = 10;
  const KIN_CAP = 600;               // 30/s x 10 s = 300, with margin
  const KIN_MAX_JOINTS = 12;
  const TRIGGER_CAP = 64;
  const RENDER_MIN_MS = 100;         // at most 10 renders per second
  const PLOT_MIN_MS = { emg: 100, kin: 200, pain: 500 };   // uPlot setData at most this often
  const SECONDARY_MIN_MS = 200;      // features, fired rules, joints table
  const HEALTH_MIN_MS = 500;         // the health table's ages and counters (changes: next render)
  const HEALTH_SILENT_MS = 1500;     // as the server's "silent"
  const BACKOFF_MIN_MS = 500;
  const BACKOFF_MAX_MS = 10000;
  const PENDING_SLOW_MS = 5000;

  const STIM_MODES = [
    ['STIM_OFF', 'Off'],
    ['STIM_RELAX', 'Relax'],
    ['STIM_MASSAGE', 'Massage'],
    ['STIM_PAIN_RELIEF', 'Pain killer'],
  ];
  const STIM_LABEL = { STIM_OFF: 'Off', STIM_RELAX: 'Relax', STIM_MASSAGE: 'Massage',
    STIM_PAIN_RELIEF: 'Pain killer', STIM_FES: 'FES' };

  const COMMAND_LABEL = {
    start: 'Start', pause: 'Pause', resume: 'Resume', stop: 'Stop', calibrate: 'Calibrate',
    reset: 'Reset E-stop latch', release_estop: 'Release E-stop',
    set_velocity_threshold_mm_s: 'Set V_T', set_wait_limit_s: 'Set t_T',
    set_emg_threshold_scale: 'Set EMG scale', set_pain_threshold: 'Set pain threshold',
    set_stim_mode: 'Set stimulation mode', set_stim_activation: 'Set stimulation activation', estop: 'EMERGENCY STOP',
  };

  const SERIES_COLORS = ['#1565c0', '#6a1b9a', '#00838f', '#ef6c00', '#2e7d32', '#ad1457', '#4e342e', '#37474f'];

  // ---------------------------------------------------------------------------------------------
  // Small helpers
  // ---------------------------------------------------------------------------------------------
  const $ = (id) => document.getElementById(id);

  function h(tag, attrs, children) {
    const e = document.createElement(tag);
    if (attrs) {
      for (const k of Object.keys(attrs)) {
        const v = attrs[k];
        if (v === undefined || v === null || v === false) continue;
        if (k === 'class') e.className = v;
        else if (k === 'text') e.textContent = v;
        else if (k.startsWith('on') && typeof v === 'function') e.addEventListener(k.slice(2), v);
        else e.setAttribute(k, v === true ? '' : String(v));
      }
    }
    if (children !== undefined && children !== null) {
      for (const c of (Array.isArray(children) ? children : [children])) {
        if (c === null || c === undefined || c === false) continue;
        e.appendChild(typeof c === 'string' || typeof c === 'number' ? document.createTextNode(String(c)) : c);
      }
    }
    return e;
  }

  function num(v) {
    if (v === null || v === undefined || v === '') return NaN;
    const n = typeof v === 'number' ? v : typeof v === 'string' ? Number(v) : NaN;
    return Number.isFinite(n) ? n : NaN;
  }
  // A plain object (a sample's data, an entry of a list), or an empty one.
  function obj(v) { return v !== null && typeof v === 'object' && !Array.isArray(v) ? v : {}; }
  function list(v) { return Array.isArray(v) ? v : []; }
  function str(v) { return v === null || v === undefined ? '' : typeof v === 'object' ? '' : String(v); }

  function fmt(v, digits) {
    const n = num(v);
    return Number.isFinite(n) ? n.toFixed(digits === undefined ? 1 : digits) : '–';
  }

  function nsToMs(ns) { return num(ns) / 1e6; }
  function nsToS(ns) { return num(ns) / 1e9; }

  function clockText(ns) {
    const ms = nsToMs(ns);
    if (!Number.isFinite(ms) || ms <= 0 || ms > 8.64e15) return '–';
    const d = new Date(ms);
    const p = (x, n) => String(x).padStart(n || 2, '0');
    return `${p(d.getHours())}:${p(d.getMinutes())}:${p(d.getSeconds())}.${p(d.getMilliseconds(), 3)}`;
  }

  function ageText(ms) {
    if (!Number.isFinite(ms)) return '–';
    if (ms < 1000) return `${Math.max(0, Math.round(ms))} ms`;
    if (ms < 60000) return `${(ms / 1000).toFixed(1)} s`;
    return `${Math.round(ms / 1000)} s`;
  }

  // An enumerator name shown with its prefix small: the text stays the IDL name (PHASE_RUNNING).
  const ENUM_PREFIXES = ['PHASE_', 'AAN_', 'STIM_', 'ROBOT_', 'HEALTH_', 'EVENT_', 'VERDICT_', 'CMD_',
    'SAFETY_', 'CALIBRATION_', 'SAFE_', 'PAIN_', 'PROTOCOL_', 'AMPLITUDE_'];
  function setEnum(elem, name) {
    const s = name === null || name === undefined || name === '' || typeof name === 'object' ? '–' : String(name);
    if (elem.dataset.value === s) return;
    elem.dataset.value = s;
    elem.textContent = '';
    const pre = ENUM_PREFIXES.find((p) => s.startsWith(p) && s.length > p.length);
    if (pre) {
      elem.appendChild(h('span', { class: 'enum-prefix' }, pre));
      elem.appendChild(breakable(h('span', { class: 'enum-name' }), s.slice(pre.length)));
    } else {
      breakable(elem, s);
    }
  }
  // Text with a line-break opportunity after each underscore (the text itself unchanged).
  function breakable(elem, s) {
    const parts = s.split('_');
    parts.forEach((p, i) => {
      elem.appendChild(document.createTextNode(i < parts.length - 1 ? p + '_' : p));
      if (i < parts.length - 1) elem.appendChild(document.createElement('wbr'));
    });
    return elem;
  }
  function enumNode(name, cls) {
    const e = h('span', { class: 'enum' + (cls ? ' ' + cls : '') });
    setEnum(e, name);
    return e;
  }
  function pct(v) { return `${Math.max(0, Math.min(100, Number.isFinite(v) ? v : 0))}%`; }
  function barFill(p) {
    const i = document.createElement('i');
    i.style.width = pct(p);
    return i;
  }
  // DOM writes only when the value differs (a read of text, a class or a data attribute is not a
  // layout read).
  function setText(elem, s) {
    if (elem && elem.textContent !== s) elem.textContent = s;
  }
  function setData(elem, key, s) {
    if (elem && elem.dataset[key] !== s) elem.dataset[key] = s;
  }
  function setClass(elem, s) {
    if (elem && elem.className !== s) elem.className = s;
  }
  function setWidth(elem, s) {
    if (elem && elem.style.width !== s) elem.style.width = s;
  }
  function prependCapped(parent, row, cap) {
    parent.insertBefore(row, parent.firstChild);
    while (parent.childElementCount > cap) parent.removeChild(parent.lastElementChild);
  }
  // Rows in arrival order, shown newest first; only the newest `cap` are built.
  function prependRows(parent, items, build, cap) {
    if (!items.length) return;
    const frag = document.createDocumentFragment();
    const from = Math.max(0, items.length - cap);
    for (let i = items.length - 1; i >= from; i--) {
      let row = null;
      try { row = build(items[i]); } catch (e) { row = null; }
      if (row) frag.appendChild(row);
    }
    parent.insertBefore(frag, parent.firstChild);
    while (parent.childElementCount > cap) parent.removeChild(parent.lastElementChild);
  }
  // A queue of at most `cap` items (the oldest dropped).
  function enqueue(q, item, cap) {
    q.push(item);
    if (q.length > 2 * cap) q.splice(0, q.length - cap);
  }

  // Plotted values stay within what a canvas and an axis can take.
  function clampY(v) { return v > 1e9 ? 1e9 : v < -1e9 ? -1e9 : v; }

  // Fixed-size ring of columns (Float64Array; NaN = no value). Column 0 is the time (s), never
  // decreasing: a row older than the last is dropped, one more than a second older restarts the
  // ring (another clock, a new session).
  class Ring {
    constructor(cap, ncols) {
      this.cap = Math.max(2, Math.floor(cap) || 2);
      this.ncols = Math.max(1, Math.min(64, Math.floor(ncols) || 1));
      this.cols = [];
      for (let i = 0; i < this.ncols; i++) this.cols.push(new Float64Array(this.cap));
      this.head = 0;
      this.len = 0;
    }
    clear() { this.head = 0; this.len = 0; }
    lastT() { return this.len ? this.cols[0][(this.head - 1 + this.cap) % this.cap] : NaN; }
    accept(t) {
      if (!Number.isFinite(t)) return false;
      if (this.len) {
        const last = this.lastT();
        if (t < last - 1) this.clear();
        else if (t < last) return false;
      }
      return true;
    }
    push(vals) {
      const t = vals[0];
      if (!this.accept(t)) return false;
      const i = this.head;
      this.cols[0][i] = t;
      for (let c = 1; c < this.ncols; c++) {
        const v = vals[c];
        this.cols[c][i] = typeof v === 'number' && Number.isFinite(v) ? clampY(v) : NaN;
      }
      this.head = (i + 1) % this.cap;
      if (this.len < this.cap) this.len++;
      return true;
    }
    // The same for four columns, without an array per row.
    push4(t, a, b, c) {
      if (!this.accept(t)) return false;
      const i = this.head;
      const k = this.cols;
      k[0][i] = t;
      if (this.ncols > 1) k[1][i] = Number.isFinite(a) ? clampY(a) : NaN;
      if (this.ncols > 2) k[2][i] = Number.isFinite(b) ? clampY(b) : NaN;
      if (this.ncols > 3) k[3][i] = Number.isFinite(c) ? clampY(c) : NaN;
      this.head = (i + 1) % this.cap;
      if (this.len < this.cap) this.len++;
      return true;
    }
    // uPlot data: x relative to x0 (s), rows with x >= xmin only, NaN -> null.
    toData(x0, xmin) {
      const cap = this.cap, n = this.len, t = this.cols[0];
      const start = (this.head - n + cap) % cap;
      // the first row inside the window (the times are sorted)
      let lo = 0, hi = n;
      while (lo < hi) {
        const mid = (lo + hi) >> 1;
        if (t[(start + mid) % cap] - x0 < xmin) lo = mid + 1; else hi = mid;
      }
      const m = n - lo;
      // The arrays handed to uPlot are reused from one setData to the next (filled right before it).
      if (!this.out) { this.out = []; for (let c = 0; c < this.ncols; c++) this.out.push([]); }
      const out = this.out;
      for (let c = 0; c < this.ncols; c++) out[c].length = m;
      for (let k = 0; k < m; k++) {
        const i = (start + lo + k) % cap;
        out[0][k] = t[i] - x0;
        for (let c = 1; c < this.ncols; c++) {
          const v = this.cols[c][i];
          out[c][k] = v === v ? v : null;   // NaN -> null (a gap)
        }
      }
      return out;
    }
  }

  // ---------------------------------------------------------------------------------------------
  // State
  // ---------------------------------------------------------------------------------------------
  const lastSample = {};
  const stats = { emgPoints: 0, samples: 0, answers: [] };

  const S = {
    user: null, role: null, userBeds: [], canCommand: false,
    loggedIn: false,
    ws: null, connected: false, helloSeen: false, backoffMs: BACKOFF_MIN_MS, reconnectTimer: null,
    reconnectAt: 0, closing: false,
    serverOffsetMs: 0,
    watched: null,          // bed shown
    nextId: 1,
    pending: new Map(),     // id -> {li, sentAt, what}
    tiles: new Map(),       // bed -> {el, refs}
    overviewBeds: [],
    overviewDirty: false,
    answers: [],            // answers not shown yet
    errors: [],             // the console's error frames not shown yet
    droppedTotal: 0, droppedCount: 0, droppedDirty: false,
  };

  // Bed view data (reset when the watched bed changes).
  let B = null;
  function freshBed() {
    return {
      state: null, stateAt: 0,
      overview: null,
      pain: null, painAt: 0,
      calibration: null,
      features: null,
      env: [],                // per channel: latest rms_uv
      restCal: null, lastTrigger: null,
      triggers: [],           // {t (s), channel}
      emg: [],                // per channel Ring [t, raw, env, thr]
      emgLastT0: NaN, emgLastCount: 0,
      painRing: new Ring(PAIN_CAP, 3),      // t, pain, threshold
      kinRing: null, kinJoints: [],         // t, v (mm/s), V_T, joints...
      joint: null,
      stim: null, stimCommand: null,
      robot: null, robotCommand: null,
      health: new Map(),      // service -> {data, at}
      healthShape: '',        // the services listed, in order
      healthAt: 0,            // last render of the health table
      secondaryAt: 0,         // last render of the features, rules and joints
      seen: new Set(),        // events already listed
      audit: [], safety: [], outcomes: [],   // rows not shown yet
      plotAt: { emg: 0, kin: 0, pain: 0 },    // last setData of each plot (performance.now())
      sig: { stimCaption: '', robot: '', rules: '' },
      dirty: { state: true, emg: true, pain: true, kin: true, joints: true, features: true, rules: true, stim: true,
        robot: true, health: true, healthNow: true, cal: true },
    };
  }

  // ---------------------------------------------------------------------------------------------
  // Exposed for tests
  // ---------------------------------------------------------------------------------------------
  function send(obj) {
    const ws = S.ws;
    if (!ws || ws.readyState !== WebSocket.OPEN) return false;
    ws.send(typeof obj === 'string' ? obj : JSON.stringify(obj));
    return true;
  }
  window.rehabConsole = {
    get ws() { return S.ws; },
    lastSample,
    stats,
    send,
  };


  // ---------------------------------------------------------------------------------------------
  // Log-in
  // ---------------------------------------------------------------------------------------------
  function show(elem, on) { if (elem && elem.hidden !== !on) elem.hidden = !on; }

  async function boot() {
    let r;
    try {
      r = await fetch('/api/me', { credentials: 'same-origin', cache: 'no-store' });
    } catch (e) {
      setText($('boot-message'), 'The console cannot be reached. Trying again…');
      show($('boot-message'), true);
      setTimeout(boot, 3000);
      return;
    }
    if (r.status === 200) {
      let me = null;
      try { me = await r.json(); } catch (e) { me = null; }
      if (me) { startSession(me); return; }
    }
    if (r.status === 401 || r.status === 200) { showLogin(); return; }
    setText($('boot-message'), `The console answered ${r.status}. Trying again…`);
    show($('boot-message'), true);
    setTimeout(boot, 3000);
  }

  function showLogin(message) {
    S.loggedIn = false;
    show($('boot-message'), false);
    show($('login-section'), true);
    show($('overview-section'), false);
    show($('bed-view'), false);
    show($('user-box'), false);
    show($('keyboard-help'), false);
    show($('disconnected-banner'), false);
    show($('readonly-badge'), false);
    removeCommandUi();
    const err = $('login-error');
    if (message) { err.textContent = message; show(err, true); } else { show(err, false); }
    setTimeout(() => { const u = $('login-user'); if (u && !u.value) u.focus(); }, 0);
  }

  async function onLoginSubmit(ev) {
    ev.preventDefault();
    const user = $('login-user').value.trim();
    const password = $('login-password').value;
    const err = $('login-error');
    const submit = $('login-submit');
    if (!user || !password) {
      err.textContent = 'Enter the user and the password.';
      show(err, true);
      return;
    }
    submit.disabled = true;
    show(err, false);
    try {
      const r = await fetch('/api/login', {
        method: 'POST', credentials: 'same-origin', cache: 'no-store',
        headers: { 'Content-Type': 'application/json' },
        body: JSON.stringify({ user, password }),
      });
      let body = null;
      try { body = await r.json(); } catch (e) { body = null; }
      if (r.status === 200) {
        $('login-password').value = '';
        // /api/me tells whether this console can command (the log-in answer does not).
        let me = null;
        try {
          const m = await fetch('/api/me', { credentials: 'same-origin', cache: 'no-store' });
          if (m.status === 200) me = await m.json();
        } catch (e) { me = null; }
        if (!me && body) me = { user: body.user, role: body.role, beds: body.beds, can_command: false };
        if (!me) { err.textContent = 'Logged in, but the console did not confirm the session.'; show(err, true); return; }
        startSession(me);
        return;
      }
      const text = body && typeof body.error === 'string' && body.error ? body.error
        : r.status === 429 ? 'Too many failed log-ins: try again in a minute.'
          : r.status === 401 ? 'Wrong user or password.' : `Log-in failed (${r.status}).`;
      err.textContent = text;
      err.dataset.status = String(r.status);
      show(err, true);
    } catch (e) {
      err.textContent = 'The console cannot be reached.';
      show(err, true);
    } finally {
      submit.disabled = false;
    }
  }

  async function logout() {
    S.loggedIn = false;
    closeSocket();
    try { await fetch('/api/logout', { method: 'POST', credentials: 'same-origin', cache: 'no-store' }); } catch (e) { /* ignore */ }
    S.watched = null;
    B = null;
    showLogin();
  }

  function startSession(me) {
    S.loggedIn = true;
    applyIdentity(me.user, me.role, me.beds, !!me.can_command);
    show($('boot-message'), false);
    show($('login-section'), false);
    show($('user-box'), true);
    show($('overview-section'), true);
    show($('bed-view'), !!S.watched);
    connect();
  }

  function applyIdentity(user, role, beds, canCommand) {
    if (user !== undefined && user !== null) S.user = String(user);
    if (role !== undefined && role !== null) S.role = String(role);
    if (Array.isArray(beds)) S.userBeds = beds.map(String);
    S.canCommand = !!canCommand;
    setText($('user-name'), S.user || '');
    setText($('user-role'), S.role || '');
    show($('readonly-badge'), !S.canCommand);
    if (S.canCommand) ensureCommandUi(); else removeCommandUi();
    for (const [bed, t] of S.tiles) updateTileEstop(bed, t);
  }

  function holdsBed(bed) {
    return S.userBeds.length === 0 || S.userBeds.indexOf(bed) >= 0;
  }

  // ---------------------------------------------------------------------------------------------
  // WebSocket
  // ---------------------------------------------------------------------------------------------
  function wsUrl() {
    const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
    return `${proto}//${location.host}/ws`;
  }

  function connect() {
    if (!S.loggedIn) return;
    if (S.reconnectTimer) { clearTimeout(S.reconnectTimer); S.reconnectTimer = null; }
    if (S.ws && (S.ws.readyState === WebSocket.OPEN || S.ws.readyState === WebSocket.CONNECTING)) return;
    let ws;
    try {
      ws = new WebSocket(wsUrl(), SUBPROTOCOL);
    } catch (e) {
      scheduleReconnect();
      return;
    }
    S.ws = ws;
    S.helloSeen = false;
    setConnected(false, 'Connecting…');
    ws.onopen = () => {
      if (S.ws !== ws) return;
      setConnected(true);
    };
    ws.onmessage = (ev) => {
      if (S.ws !== ws) return;
      if (typeof ev.data !== 'string') return;
      let m;
      try { m = JSON.parse(ev.data); } catch (e) { logLocal('error', 'The console sent a frame that is not JSON.'); return; }
      try { onMessage(m); } catch (e) { console.error('message handling failed', e); }
    };
    ws.onclose = () => {
      if (S.ws !== ws) return;
      const hadHello = S.helloSeen;
      S.ws = null;
      setConnected(false);
      failPending('connection closed before the answer');
      if (!S.loggedIn || S.closing) return;
      if (!hadHello) {
        // Refused before or at the upgrade: maybe the session ended.
        recheckSession();
      } else {
        scheduleReconnect();
      }
    };
    ws.onerror = () => { /* onclose follows */ };
  }

  async function recheckSession() {
    try {
      const r = await fetch('/api/me', { credentials: 'same-origin', cache: 'no-store' });
      if (r.status === 401) { closeSocket(); showLogin('The session has ended: log in again.'); return; }
      if (r.status === 200) {
        const me = await r.json();
        applyIdentity(me.user, me.role, me.beds, !!me.can_command);
      }
    } catch (e) { /* the console is down: keep trying */ }
    scheduleReconnect();
  }

  function scheduleReconnect() {
    if (!S.loggedIn || S.reconnectTimer) return;
    const delay = S.backoffMs;
    S.backoffMs = Math.min(BACKOFF_MAX_MS, S.backoffMs * 2);
    S.reconnectAt = Date.now() + delay;
    S.reconnectTimer = setTimeout(() => { S.reconnectTimer = null; connect(); }, delay);
    updateReconnectText();
  }

  function closeSocket() {
    if (S.reconnectTimer) { clearTimeout(S.reconnectTimer); S.reconnectTimer = null; }
    const ws = S.ws;
    S.ws = null;
    if (ws) { try { ws.close(1000, 'log out'); } catch (e) { /* ignore */ } }
    setConnected(false);
  }

  function setConnected(on, text) {
    S.connected = on;
    const st = $('conn-status');
    setText(st, on ? 'connected' : 'disconnected');
    st.classList.toggle('pill-ok', on);
    st.classList.toggle('pill-bad', !on);
    show($('disconnected-banner'), !on && S.loggedIn);
    document.body.classList.toggle('offline', !on && S.loggedIn);
    if (text) setText($('reconnect-text'), text);
    updateEstopButton();
  }

  function updateReconnectText() {
    if (S.connected) return;
    if (S.reconnectTimer) {
      const s = Math.max(0, Math.ceil((S.reconnectAt - Date.now()) / 1000));
      setText($('reconnect-text'), `Reconnecting in ${s} s…`);
    }
  }


  // ---------------------------------------------------------------------------------------------
  // Messages: data only (the render shows them)
  // ---------------------------------------------------------------------------------------------
  function onMessage(m) {
    if (!m || typeof m !== 'object' || Array.isArray(m)) return;
    switch (m.type) {
      case 'sample': onSample(m); break;
      case 'emg': onEmg(m); break;
      case 'overview': onOverview(m); break;
      case 'answer': onAnswer(m); break;
      case 'dropped': onDropped(m); break;
      case 'hello': onHello(m); break;
      case 'error': enqueue(S.errors, `Console error: ${str(m.text) || '(no text)'}`, 20); scheduleRender(); break;
      default: break;
    }
  }

  function onHello(m) {
    S.helloSeen = true;
    S.backoffMs = BACKOFF_MIN_MS;
    const t = nsToMs(m.server_time_ns);
    S.serverOffsetMs = Number.isFinite(t) ? t - Date.now() : 0;
    applyIdentity(m.user, m.role, Array.isArray(m.beds) ? m.beds : undefined, !!m.can_command);
    show($('keyboard-help'), S.canCommand);
    const serverBed = (m.bed === null || m.bed === undefined || typeof m.bed === 'object') ? null : String(m.bed);
    let want = S.watched;
    if (!want && serverBed) want = serverBed;
    if (!want && S.userBeds.length === 1) want = S.userBeds[0];
    if (want) {
      if (serverBed !== want) send({ type: 'watch', bed: want });
      showBed(want);
    } else {
      showOverview(false);
    }
  }

  function serverNowS() { return (Date.now() + S.serverOffsetMs) / 1000; }

  function onOverview(m) {
    const beds = [];
    for (const b of list(m.beds)) {
      if (b === null || typeof b !== 'object' || Array.isArray(b)) continue;
      if (b.bed === null || b.bed === undefined || typeof b.bed === 'object' || b.bed === '') continue;
      beds.push(b);
    }
    S.overviewBeds = beds;
    S.overviewDirty = true;
    if (B && S.watched !== null && !B.state) {
      // Until the bed's own SessionState arrives, the overview fills its header.
      for (const b of beds) {
        if (String(b.bed) === S.watched) { B.overview = b; B.dirty.state = true; }
      }
    }
    scheduleRender();
  }

  function onSample(m) {
    stats.samples++;
    if (!B || S.watched === null || String(m.bed) !== S.watched) return;
    const topic = typeof m.topic === 'string' ? m.topic : '';
    const d = obj(m.data);
    lastSample[topic] = d;
    const dirty = B.dirty;
    switch (topic) {
      case 'rehab/stim/status': {
        const prev = B.stim;
        B.stim = d; dirty.stim = true;
        if (!prev || prev.armed !== d.armed || prev.estop_latched !== d.estop_latched || stimZero(prev) !== stimZero(d)) renderSafetyNow();
        break;
      }
      case 'rehab/robot/status': {
        const prev = B.robot;
        B.robot = d; dirty.robot = true;
        if (!prev || prev.mode !== d.mode || prev.armed !== d.armed || prev.estop_latched !== d.estop_latched) renderSafetyNow();
        break;
      }
      case 'rehab/health/heartbeat': {
        const svc = str(d.service) || '?';
        const prev = B.health.get(svc);
        // a new service or a change of its state or detail is shown at the next render
        if (!prev || prev.data.state !== d.state || prev.data.detail !== d.detail) dirty.healthNow = true;
        B.health.set(svc, { data: d, at: Date.now() });
        dirty.health = true;
        break;
      }
      case 'rehab/session/state': {
        const prev = B.state;
        B.state = d; B.stateAt = Date.now(); dirty.state = true; dirty.cal = true;
        if (!prev || prev.estop_engaged !== d.estop_engaged || prev.phase !== d.phase) renderSafetyNow();
        break;
      }
      case 'rehab/robot/joint_state': onJointState(d); break;
      case 'rehab/stim/command': B.stimCommand = d; dirty.stim = true; break;
      case 'rehab/robot/command': B.robotCommand = d; dirty.robot = true; break;
      case 'rehab/emg/features':
        B.features = d;
        if (Array.isArray(d.channels)) B.env = d.channels.slice(0, EMG_MAX_CHANNELS).map((c) => num(obj(c).rms_uv));
        dirty.features = true;
        break;
      case 'rehab/pain/estimate': {
        B.pain = d; B.painAt = Date.now();
        const t = nsToS(d.source_timestamp_ns);
        const thr = B.state ? num(B.state.pain_threshold) : NaN;
        if (Number.isFinite(t)) B.painRing.push([t, num(d.pain), thr]);
        dirty.pain = true; dirty.rules = true; dirty.state = true;
        break;
      }
      case 'rehab/session/events': if (firstTime(topic, d)) enqueue(B.audit, d, LOG_CAP); break;
      case 'rehab/session/outcome': if (firstTime(topic, d)) enqueue(B.outcomes, d, OUTCOME_CAP); break;
      case 'rehab/safety/events': if (firstTime(topic, d)) enqueue(B.safety, { estop: false, d }, LOG_CAP); break;
      case 'rehab/safety/estop': if (firstTime(topic, d)) enqueue(B.safety, { estop: true, d }, LOG_CAP); break;
      case 'rehab/session/calibration': B.calibration = d; dirty.cal = true; break;
      case 'rehab/emg/triggers': {
        B.lastTrigger = d;
        const t = nsToS(d.source_timestamp_ns);
        if (Number.isFinite(t)) {
          const ch = num(d.channel);
          B.triggers.push({ t, channel: Number.isInteger(ch) && ch >= 0 ? ch : 0 });
          if (B.triggers.length > TRIGGER_CAP) B.triggers.shift();
        }
        dirty.emg = true; dirty.cal = true;
        break;
      }
      case 'rehab/emg/rest_calibration': B.restCal = d; dirty.cal = true; break;
      default: return;
    }
    scheduleRender();
  }

  // Events are listed once, even when sent again (a new connection, a late joiner's history).
  function firstTime(topic, d) {
    if (d.sequence_number === undefined || d.sequence_number === null) return true;
    const key = `${topic}|${str(d.source) || str(d.issuer)}|${str(d.sequence_number)}|${str(d.source_timestamp_ns)}`;
    if (B.seen.has(key)) return false;
    B.seen.add(key);
    if (B.seen.size > 4 * LOG_CAP) B.seen.delete(B.seen.values().next().value);
    return true;
  }

  function emgThreshold() {
    // In force: the rest calibration's threshold times the therapist's scale; without a rest
    // calibration, the latest trigger's (which already includes the scale).
    if (!B) return { value: NaN, channel: 0 };
    const chan = (v) => { const c = num(v); return Number.isInteger(c) && c >= 0 ? c : 0; };
    const scale = B.state ? num(B.state.emg_threshold_scale) : NaN;
    const sc = Number.isFinite(scale) ? scale : 1;
    if (B.restCal && B.restCal.valid !== false && num(B.restCal.threshold_uv) > 0) {
      return { value: num(B.restCal.threshold_uv) * sc, channel: chan(B.restCal.channel) };
    }
    if (B.lastTrigger && num(B.lastTrigger.threshold_uv) > 0) {
      return { value: num(B.lastTrigger.threshold_uv), channel: chan(B.lastTrigger.channel) };
    }
    const cal = B.calibration;
    if (cal && cal.rest_valid && num(cal.emg_threshold_uv) > 0) {
      return { value: num(cal.emg_threshold_uv) * sc, channel: 0 };
    }
    return { value: NaN, channel: 0 };
  }

  // `emg`: display points of every channel, evenly spaced from t_ns. Whatever the message holds
  // (no samples, channels of different lengths, a rate of 0, NaN or a huge one, no time), the rings
  // keep their fixed size and their times stay sorted.
  function onEmg(m) {
    if (!B || S.watched === null || String(m.bed) !== S.watched) return;
    const samples = list(m.samples);
    let total = 0;
    for (const ch of samples) if (Array.isArray(ch)) total += ch.length;
    stats.emgPoints += total;
    const nch = Math.min(samples.length, EMG_MAX_CHANNELS);
    const t0 = nsToS(m.t_ns);
    if (!nch || !Number.isFinite(t0)) { scheduleRender(); return; }
    if (B.emg.length > nch) B.emg.length = nch;      // fewer channels: their plots are rebuilt
    while (B.emg.length < nch) B.emg.push(new Ring(EMG_CAP, 4));
    const cnt = Array.isArray(samples[0]) ? samples[0].length : 0;
    // Spacing of the points: 1/rate_hz (the display rate); if that does not fit the time between
    // two messages (rate_hz being the acquisition rate), the time between messages over the count.
    const rate = num(m.rate_hz);
    let dt = rate > 0 ? 1 / rate : NaN;
    const gap = t0 - B.emgLastT0;
    if (Number.isFinite(gap) && gap > 0 && gap < 1 && B.emgLastCount > 0) {
      const measured = gap / B.emgLastCount;
      if (!Number.isFinite(dt) || dt < measured / 2 || dt > measured * 2) dt = measured;
    }
    if (!(dt >= 1e-6 && dt <= 1)) dt = cnt > 0 ? Math.min(1, Math.max(1e-6, 0.1 / cnt)) : 0.004;
    const thr = emgThreshold();
    const thrChannel = thr.channel < nch ? thr.channel : 0;
    for (let c = 0; c < nch; c++) {
      const ring = B.emg[c];
      const arr = list(samples[c]);
      const env = Number.isFinite(B.env[c]) ? B.env[c] : NaN;
      const th = c === thrChannel ? thr.value : NaN;
      let base = t0;
      const last = ring.lastT();
      if (ring.len && base <= last && base >= last - 1) base = last + dt;   // a batch that overlaps the last
      const from = Math.max(0, arr.length - EMG_CAP);
      for (let i = from; i < arr.length; i++) ring.push4(base + i * dt, num(arr[i]), env, th);
    }
    B.emgLastT0 = t0;
    B.emgLastCount = cnt;
    B.dirty.emg = true;
    scheduleRender();
  }

  function onJointState(d) {
    B.joint = d;
    const joints = list(d.joints).slice(0, KIN_MAX_JOINTS).map(obj);
    const names = joints.map((j) => str(j.name));
    if (!B.kinRing || names.length !== B.kinJoints.length || names.some((n, i) => n !== B.kinJoints[i])) {
      B.kinJoints = names;
      B.kinRing = new Ring(KIN_CAP, 3 + names.length);
      B.kinRebuild = true;
    }
    const t = nsToS(d.source_timestamp_ns);
    if (Number.isFinite(t)) {
      const vals = [t, num(d.end_effector_velocity_m_s) * 1000, B.state ? num(B.state.velocity_threshold_mm_s) : NaN];
      for (let i = 0; i < joints.length; i++) vals.push(jointDisplay(names[i], num(joints[i].position)));
      B.kinRing.push(vals);
    }
    B.dirty.kin = true;
    B.dirty.joints = true;
  }

  function isLinearJoint(name) { return /path|linear|_m$|slide|prismatic/i.test(name || ''); }
  function jointDisplay(name, v) { return isLinearJoint(name) ? v * 1000 : v * 180 / Math.PI; }
  function jointUnit(name) { return isLinearJoint(name) ? 'mm' : '°'; }

  function onAnswer(m) {
    stats.answers.push(m);
    if (stats.answers.length > 1000) stats.answers.splice(0, stats.answers.length - 1000);
    enqueue(S.answers, m, LOG_CAP);
    scheduleRender();
  }

  function onDropped(m) {
    const total = num(m.total), count = num(m.count);
    S.droppedTotal = Number.isFinite(total) ? total : S.droppedTotal + (Number.isFinite(count) ? count : 0);
    S.droppedCount = Number.isFinite(count) ? count : 0;
    S.droppedDirty = true;
    scheduleRender();
  }

  // ---------------------------------------------------------------------------------------------
  // Overview
  // ---------------------------------------------------------------------------------------------
  function renderOverview() {
    S.overviewDirty = false;
    const beds = S.overviewBeds;
    const box = $('overview');
    const seen = new Set();
    for (const b of beds) {
      const bed = String(b.bed);
      if (seen.has(bed)) continue;
      seen.add(bed);
      let t = S.tiles.get(bed);
      if (!t) {
        t = makeTile(bed);
        S.tiles.set(bed, t);
        t.el.classList.toggle('watched', bed === S.watched);
        box.appendChild(t.el);
      }
      updateTile(t, b);
    }
    for (const [bed, t] of S.tiles) {
      if (!seen.has(bed)) { t.el.remove(); S.tiles.delete(bed); }
    }
    show($('overview-empty'), seen.size === 0);
  }

  function makeTile(bed) {
    const refs = {};
    const el = h('div', { class: 'bed-tile', 'data-bed': bed, role: 'button', tabindex: '0',
      'aria-label': `Follow ${bed}` });
    const field = (label, key, cls) => {
      refs[key] = h('span', { class: 'tile-value' + (cls ? ' ' + cls : '') });
      return h('div', { class: 'tile-field tile-' + key }, [h('span', { class: 'tile-label' }, label), refs[key]]);
    };
    refs.name = h('div', { class: 'tile-name' }, bed);
    refs.estopFlag = h('div', { class: 'tile-estop-flag', hidden: true }, 'E-STOP LATCHED');
    el.appendChild(h('div', { class: 'tile-head' }, [refs.name, refs.estopFlag]));
    el.appendChild(h('div', { class: 'tile-body' }, [
      field('Phase', 'phase', 'enum'),
      field('AAN', 'aan', 'enum'),
      field('Repetition', 'rep'),
      field('Remaining', 'remaining'),
      field('Pain / threshold', 'pain'),
      field('Health', 'health'),
    ]));
    refs.painBar = h('div', { class: 'tile-painbar' }, [h('i', { class: 'tile-painbar-fill' }), h('i', { class: 'tile-painbar-thr' })]);
    el.appendChild(refs.painBar);
    refs.estopSlot = h('div', { class: 'tile-actions' });
    el.appendChild(refs.estopSlot);
    el.addEventListener('click', (ev) => {
      if (ev.target.closest('.tile-estop')) return;
      watchBed(bed);
    });
    el.addEventListener('keydown', (ev) => {
      if (ev.key === 'Enter') { ev.preventDefault(); watchBed(bed); }
    });
    const t = { el, refs, bed };
    updateTileEstop(bed, t);
    return t;
  }

  function updateTileEstop(bed, t) {
    const want = S.canCommand && holdsBed(bed);
    const have = t.refs.estopBtn;
    if (want && !have) {
      t.refs.estopBtn = h('button', { type: 'button', class: 'tile-estop', 'data-bed': bed,
        title: `Emergency stop of ${bed}` }, 'E-STOP');
      t.refs.estopBtn.addEventListener('click', (ev) => { ev.stopPropagation(); emergencyStop(bed); });
      t.refs.estopSlot.appendChild(t.refs.estopBtn);
    } else if (!want && have) {
      have.remove();
      t.refs.estopBtn = null;
    }
  }

  function updateTile(t, b) {
    const r = t.refs;
    setEnum(r.phase, b.phase);
    setEnum(r.aan, b.aan_state);
    const rep = num(b.repetition), tot = num(b.repetitions_total);
    setText(r.rep, `${Number.isFinite(rep) ? rep : '–'}/${Number.isFinite(tot) ? tot : '–'}`);
    setText(r.remaining, Number.isFinite(num(b.repetitions_remaining)) ? String(num(b.repetitions_remaining)) : '–');
    const pain = num(b.pain), thr = num(b.pain_threshold);
    setText(r.pain, `${Number.isFinite(pain) && pain >= 0 ? pain.toFixed(1) : '–'} / ${fmt(thr, 1)}`);
    const over = Number.isFinite(pain) && Number.isFinite(thr) && pain >= thr;
    r.pain.classList.toggle('bad', over);
    const fill = r.painBar.firstChild, mark = r.painBar.lastChild;
    setWidth(fill, `${Number.isFinite(pain) && pain >= 0 ? Math.min(100, pain * 10) : 0}%`);
    fill.classList.toggle('over', over);
    const left = `${Number.isFinite(thr) ? Math.min(100, Math.max(0, thr * 10)) : 100}%`;
    if (mark.style.left !== left) mark.style.left = left;
    const health = str(b.health) || '–';
    const so = num(b.services_ok), st = num(b.services_total);
    setText(r.health, `${health}${Number.isFinite(so) && Number.isFinite(st) ? ` (${so}/${st})` : ''}`);
    setClass(r.health, 'tile-value health-' + health.replace(/[^a-z]/g, ''));
    const estop = b.estop_engaged === true;
    if (r.estopFlag.hidden !== !estop) r.estopFlag.hidden = !estop;
    t.el.classList.toggle('estop', estop);
    setData(t.el, 'health', health);
    const age = num(b.age_ms);
    t.el.classList.toggle('stale', Number.isFinite(age) && age > HEALTH_SILENT_MS);
    const title = Number.isFinite(age) ? `last state ${ageText(age)} ago` : '';
    if (t.el.title !== title) t.el.title = title;
  }

  function watchBed(bed) {
    if (!send({ type: 'watch', bed })) { /* shown once connected: hello re-sends it */ }
    showBed(bed);
  }

  function showBed(bed) {
    if (S.watched !== bed || !B) {
      S.watched = bed;
      resetBedView(bed);
    }
    document.body.classList.add('watching');
    $('command-slot-bed').appendChild($('command-card'));
    show($('bed-view'), true);
    show($('back-to-overview'), true);
    setText($('overview-hint'), 'Other beds: click a tile to follow it.');
    for (const [b, t] of S.tiles) t.el.classList.toggle('watched', b === bed);
    updateEstopButton();
    scheduleRender();
  }

  function showOverview(sendWatch) {
    if (sendWatch) send({ type: 'watch', bed: null });
    S.watched = null;
    B = null;
    destroyPlots();
    document.body.classList.remove('watching');
    $('command-slot-overview').appendChild($('command-card'));
    show($('bed-view'), false);
    show($('back-to-overview'), false);
    setText($('overview-hint'), 'Select a bed to follow it.');
    setTitle('Hybrid Rehab – therapist console');
    for (const t of S.tiles.values()) t.el.classList.remove('watched');
    updateEstopButton();
  }

  let shownTitle = null;
  function setTitle(s) { if (shownTitle !== s) { shownTitle = s; document.title = s; } }

  // ---------------------------------------------------------------------------------------------
  // Bed view: reset, log rows
  // ---------------------------------------------------------------------------------------------
  function resetBedView(bed) {
    B = freshBed();
    destroyPlots();
    setText($('bed-name'), bed);
    // The command log is kept across beds: answers may come after a switch.
    $('safety-log').textContent = '';
    $('audit-log').textContent = '';
    $('health-table').tBodies[0].textContent = '';
    $('outcomes-table').tBodies[0].textContent = '';
    $('stim-table').tBodies[0].textContent = '';
    $('joints-table').tBodies[0].textContent = '';
    setText($('stim-summary'), 'No status yet.');
    $('robot-state').textContent = '';
    $('robot-state').appendChild(h('p', { class: 'hint' }, 'No status yet.'));
    $('features').textContent = '';
    $('features').appendChild(h('p', { class: 'hint' }, 'No features yet.'));
    $('rules').textContent = '';
    $('rules').appendChild(h('li', { class: 'hint' }, 'No estimate yet.'));
    setText($('stim-command'), '');
    setText($('robot-command'), '');
    setText($('state-reason'), '');
    for (const k of Object.keys(lastSample)) delete lastSample[k];
    if (S.canCommand) resetInputs();
  }

  function auditRow(d) {
    const verdict = str(d.verdict);
    const cls = verdict === 'VERDICT_REFUSED' ? 'refused' : verdict === 'VERDICT_ACCEPTED' ? 'accepted' : '';
    const parts = [
      h('span', { class: 'log-time' }, clockText(d.source_timestamp_ns)),
      h('span', { class: 'log-stime' }, `t=${fmt(d.session_time_s, 1)} s`),
      enumNode(d.kind, 'log-kind'),
    ];
    if (num(d.repetition) > 0) parts.push(h('span', { class: 'log-rep' }, `rep ${num(d.repetition)}`));
    if (d.from_state && d.to_state && d.from_state !== d.to_state) {
      parts.push(h('span', { class: 'log-trans' }, [enumNode(d.from_state), ' → ', enumNode(d.to_state)]));
    }
    if (verdict && verdict !== 'VERDICT_NONE') {
      parts.push(enumNode(verdict, 'log-verdict ' + cls));
      if (d.command) parts.push(enumNode(d.command, 'log-command'));
    }
    parts.push(h('span', { class: 'log-text' }, str(d.text)));
    return h('li', { class: 'log-row ' + cls, 'data-kind': str(d.kind), 'data-verdict': verdict }, parts);
  }

  function safetyRow(item) {
    const d = item.d;
    if (item.estop) {
      const engaged = d.engaged === true;
      return h('li', { class: 'log-row ' + (engaged ? 'alarm estop' : 'cleared'), 'data-kind': 'EMERGENCY_STOP' }, [
        h('span', { class: 'log-time' }, clockText(d.source_timestamp_ns)),
        h('span', { class: 'log-kind' }, engaged ? 'EMERGENCY STOP engaged' : 'EMERGENCY STOP reset'),
        h('span', { class: 'log-src' }, `by ${str(d.issuer) || '?'}`),
        h('span', { class: 'log-text' }, str(d.reason)),
      ]);
    }
    const kind = str(d.kind);
    const cls = kind === 'SAFETY_CLEARED' ? 'cleared' : 'alarm';
    return h('li', { class: 'log-row ' + cls, 'data-kind': kind }, [
      h('span', { class: 'log-time' }, clockText(d.source_timestamp_ns)),
      enumNode(kind, 'log-kind'),
      h('span', { class: 'log-src' }, `${str(d.source) || '?'} → ${str(d.subject) || '?'}`),
      h('span', { class: 'log-text' }, str(d.reason) + (d.offender ? ` (offender ${str(d.offender)})` : '')),
    ]);
  }

  function outcomeRow(d) {
    const s = (v) => (num(v) >= 0 ? `${fmt(v, 2)} s` : '–');
    return h('tr', null, [
      h('td', null, String(num(d.repetition))),
      h('td', null, enumNode(d.final_state)),
      h('td', null, s(d.trigger_time_s)),
      h('td', null, s(d.fes_onset_s)),
      h('td', null, s(d.mech_onset_s)),
      h('td', null, s(d.completion_time_s)),
      h('td', null, `${fmt(num(d.range_of_motion_m) * 1000, 0)} mm`),
      h('td', null, num(d.peak_pain) >= 0 ? fmt(d.peak_pain, 1) : '–'),
    ]);
  }

  function renderLogs() {
    if (B.audit.length) { prependRows($('audit-log'), B.audit, auditRow, LOG_CAP); B.audit = []; }
    if (B.safety.length) { prependRows($('safety-log'), B.safety, safetyRow, LOG_CAP); B.safety = []; }
    if (B.outcomes.length) { prependRows($('outcomes-table').tBodies[0], B.outcomes, outcomeRow, OUTCOME_CAP); B.outcomes = []; }
  }

  // ---------------------------------------------------------------------------------------------
  // Commands, answers
  // ---------------------------------------------------------------------------------------------
  function logLocal(kind, text) {
    const li = h('li', { class: 'log-row local ' + kind }, [
      h('span', { class: 'log-time' }, clockText(Date.now() * 1e6)),
      h('span', { class: 'log-text' }, text),
    ]);
    prependCapped($('command-log'), li, LOG_CAP);
  }

  function describe(cmd) {
    let s = COMMAND_LABEL[cmd.command || cmd.type] || cmd.command || cmd.type;
    if (cmd.value !== undefined) s += ` = ${cmd.value}`;
    if (cmd.mode !== undefined) s += ` = ${STIM_LABEL[cmd.mode] || cmd.mode}`;
    if (cmd.activation !== undefined) s += ` = ${cmd.activation === 'STIM_ACTIVATION_MANUAL' ? 'manual' : 'automatic'}`;
    return `${s} (${cmd.bed})`;
  }

  function sendTracked(obj) {
    const id = obj.id;
    const li = h('li', { class: 'log-row cmd-entry pending', 'data-id': String(id) }, [
      h('span', { class: 'log-time' }, clockText(Date.now() * 1e6)),
      h('span', { class: 'cmd-id' }, `#${id}`),
      h('span', { class: 'cmd-what' }, describe(obj)),
      h('span', { class: 'cmd-status' }, 'pending…'),
    ]);
    if (!send(obj)) {
      li.classList.remove('pending');
      li.classList.add('failed');
      li.querySelector('.cmd-status').textContent = 'NOT SENT: not connected';
      prependCapped($('command-log'), li, LOG_CAP);
      return false;
    }
    S.pending.set(String(id), { li, sentAt: Date.now(), obj });
    prependCapped($('command-log'), li, LOG_CAP);
    updatePendingIndicator();
    return true;
  }

  function command(name, extra) {
    if (!S.canCommand) return;
    const bed = S.watched;
    if (!bed) { logLocal('error', 'Select a bed first.'); return; }
    const obj = Object.assign({ type: 'command', id: S.nextId++, bed, command: name }, extra || {});
    sendTracked(obj);
  }

  function emergencyStop(bed) {
    if (!S.canCommand) return;
    const target = bed || S.watched;
    if (!target) {
      logLocal('error', 'EMERGENCY STOP: no bed shown. Use the E-STOP button of the bed\'s tile.');
      flashTileStops();
      return;
    }
    // The frame first: the command log's row and the button's feedback come after it.
    const obj = { type: 'estop', id: S.nextId++, bed: target };
    const ok = sendTracked(obj);
    const btn = $('estop-button');
    if (btn && target === S.watched) {
      btn.classList.add(ok ? 'sent' : 'failed');
      setTimeout(() => btn.classList.remove('sent', 'failed'), 1500);
    }
  }

  function flashTileStops() {
    document.body.classList.add('flash-stops');
    setTimeout(() => document.body.classList.remove('flash-stops'), 1200);
  }

  function renderAnswers() {
    const q = S.answers;
    S.answers = [];
    for (const m of q) {
      const id = m.id === undefined || m.id === null || typeof m.id === 'object' ? '' : String(m.id);
      const accepted = m.accepted === true;
      const p = S.pending.get(id);
      let li;
      if (p) {
        li = p.li;
        S.pending.delete(id);
      } else {
        li = h('li', { class: 'log-row cmd-entry', 'data-id': id }, [
          h('span', { class: 'log-time' }, clockText(Date.now() * 1e6)),
          h('span', { class: 'cmd-id' }, `#${id}`),
          h('span', { class: 'cmd-what' }, '(sent outside this page)'),
          h('span', { class: 'cmd-status' }, ''),
        ]);
        prependCapped($('command-log'), li, LOG_CAP);
      }
      li.classList.remove('pending', 'slow');
      li.classList.add('answer', accepted ? 'accepted' : 'refused');
      li.classList.remove(accepted ? 'refused' : 'accepted');
      li.setAttribute('data-accepted', accepted ? 'true' : 'false');
      li.setAttribute('data-by', str(m.by));
      const status = li.querySelector('.cmd-status');
      if (status) {
        status.textContent = '';
        status.appendChild(h('strong', null, accepted ? 'ACCEPTED' : 'REFUSED'));
        status.appendChild(document.createTextNode(` by ${str(m.by) || '?'}${m.text ? ': ' + str(m.text) : ''}`));
      }
    }
    updatePendingIndicator();
  }

  function failPending(text) {
    if (S.answers.length) renderAnswers();   // answers received before the close
    for (const [, p] of S.pending) {
      p.li.classList.remove('pending', 'slow');
      p.li.classList.add('failed');
      p.li.querySelector('.cmd-status').textContent = `no answer: ${text}`;
    }
    S.pending.clear();
    updatePendingIndicator();
  }

  function updatePendingIndicator() {
    const n = S.pending.size;
    const ind = $('pending-indicator');
    setText(ind, `${n} pending`);
    show(ind, n > 0);
  }

  function renderDropped() {
    S.droppedDirty = false;
    const d = $('dropped');
    setText(d, `display thinned: ${S.droppedTotal} dropped`);
    setData(d, 'count', String(S.droppedCount));
    setData(d, 'total', String(S.droppedTotal));
    show(d, true);
  }

  // ---------------------------------------------------------------------------------------------
  // Command UI (therapists only; absent from the DOM otherwise)
  // ---------------------------------------------------------------------------------------------
  function ensureCommandUi() {
    if (!$('controls')) {
      const slot = $('controls-slot');
      slot.appendChild(buildControls());
      if (B) resetInputs();
    }
    if (!$('estop-button')) {
      const btn = h('button', { type: 'button', id: 'estop-button', class: 'estop-button',
        'aria-label': 'Emergency stop of the bed shown (Space or Escape)' }, [
        h('span', { class: 'estop-main' }, 'EMERGENCY STOP'),
        h('span', { id: 'estop-sub', class: 'estop-sub' }, 'Space / Esc'),
      ]);
      btn.addEventListener('click', () => emergencyStop(null));
      document.body.appendChild(btn);
      document.body.classList.add('has-estop');
    }
    updateEstopButton();
  }

  function removeCommandUi() {
    const c = $('controls'); if (c) c.remove();
    const e = $('estop-button'); if (e) e.remove();
    document.body.classList.remove('has-estop');
    show($('keyboard-help'), false);
  }

  function updateEstopButton() {
    const btn = $('estop-button');
    if (!btn) return;
    const sub = $('estop-sub');
    btn.classList.toggle('no-bed', !S.watched);
    btn.classList.toggle('offline', !S.connected);
    if (!S.connected) setText(sub, 'NOT CONNECTED – use the hardware stop');
    else if (!S.watched) setText(sub, 'select a bed: use the STOP of its tile');
    else setText(sub, `${S.watched} · Space / Esc`);
  }

  function buildControls() {
    const btn = (id, label, cmd, cls) => {
      const b = h('button', { type: 'button', id, class: 'btn ' + (cls || '') }, label);
      b.addEventListener('click', () => command(cmd));
      return b;
    };
    const param = (label, unit, inputId, applyId, cmd, step, min, max, inforceId) => {
      const input = h('input', { id: inputId, type: 'number', step, min, max, inputmode: 'decimal' });
      input.addEventListener('input', () => { input.dataset.dirty = '1'; });
      const apply = h('button', { type: 'button', id: applyId, class: 'btn' }, 'Apply');
      const go = () => {
        const v = num(input.value);
        if (!Number.isFinite(v)) { logLocal('error', `${label}: enter a number.`); input.focus(); return; }
        command(cmd, { value: v });
        input.dataset.dirty = '';
      };
      apply.addEventListener('click', go);
      input.addEventListener('keydown', (ev) => { if (ev.key === 'Enter') { ev.preventDefault(); go(); } });
      return h('div', { class: 'param-row' }, [
        h('label', { for: inputId }, [label, unit ? h('span', { class: 'unit' }, ` (${unit})`) : null]),
        input, apply,
        h('span', { class: 'inforce' }, ['in force ', h('strong', { id: inforceId }, '–')]),
      ]);
    };
    const select = h('select', { id: 'stim-mode-select' },
      STIM_MODES.map(([v, l]) => h('option', { value: v }, l)));
    const stimApply = h('button', { type: 'button', id: 'stim-mode-apply', class: 'btn' }, 'Apply');
    stimApply.addEventListener('click', () => command('set_stim_mode', { mode: select.value }));
    // Who chooses the mode: the pain estimate (automatic) or the therapist (manual, the mode above).
    const activation = h('select', { id: 'stim-activation-select' },
      [['STIM_ACTIVATION_AUTOMATIC', 'Automatic (pain estimate)'], ['STIM_ACTIVATION_MANUAL', 'Manual']].map(([v, l]) => h('option', { value: v }, l)));
    const activationApply = h('button', { type: 'button', id: 'stim-activation-apply', class: 'btn' }, 'Apply');
    activationApply.addEventListener('click', () => command('set_stim_activation', { activation: activation.value }));

    return h('div', { id: 'controls', class: 'card controls' }, [
      h('div', { class: 'card-head' }, [h('h3', null, 'Session controls')]),
      h('div', { class: 'btn-row' }, [
        btn('cmd-start', 'Start', 'start', 'btn-go'),
        btn('cmd-pause', 'Pause', 'pause'),
        btn('cmd-resume', 'Resume', 'resume'),
        btn('cmd-stop', 'Stop', 'stop', 'btn-warn'),
        btn('cmd-calibrate', 'Calibrate', 'calibrate'),
      ]),
      h('div', { class: 'btn-row btn-row-recovery' }, [
        h('span', { class: 'row-label' }, 'After an E-stop:'),
        btn('cmd-release-estop', 'Release E-stop', 'release_estop'),
        btn('cmd-reset', 'Reset latch', 'reset'),
      ]),
      h('div', { class: 'params' }, [
        param('V_T', 'mm/s', 'vt-input', 'vt-apply', 'set_velocity_threshold_mm_s', '1', '0', null, 'vt-inforce'),
        param('t_T', 's', 'tt-input', 'tt-apply', 'set_wait_limit_s', '0.1', '0', null, 'tt-inforce'),
        param('EMG scale', '×', 'emg-scale-input', 'emg-scale-apply', 'set_emg_threshold_scale', '0.05', '0', null, 'emg-scale-inforce'),
        param('Pain threshold', '0–10', 'pain-threshold-input', 'pain-threshold-apply', 'set_pain_threshold', '0.1', '0', '10', 'pain-threshold-inforce'),
        h('div', { class: 'param-row' }, [
          h('label', { for: 'stim-activation-select' }, 'Stimulation activation'),
          activation, activationApply,
          h('span', { class: 'inforce' }, ['in force ', h('strong', { id: 'stim-activation-inforce' }, '–')]),
        ]),
        h('div', { class: 'param-row' }, [
          h('label', { for: 'stim-mode-select' }, 'Stimulation (manual)'),
          select, stimApply,
          h('span', { class: 'inforce' }, ['in force ', h('strong', { id: 'stim-mode-inforce' }, '–')]),
        ]),
      ]),
    ]);
  }

  function resetInputs() {
    for (const id of ['vt-input', 'tt-input', 'emg-scale-input', 'pain-threshold-input']) {
      const i = $(id);
      if (i) { i.value = ''; i.dataset.dirty = ''; i.dataset.filled = ''; }
    }
  }

  function fillInput(id, v, digits) {
    const i = $(id);
    if (!i || !Number.isFinite(v)) return;
    // Fill once from the state in force; never overwrite what the therapist is typing.
    if (i.dataset.filled === '1' || i.dataset.dirty === '1' || document.activeElement === i) return;
    i.value = digits === undefined ? String(v) : v.toFixed(digits);
    i.dataset.filled = '1';
  }

  // ---------------------------------------------------------------------------------------------
  // Keyboard E-stop
  // ---------------------------------------------------------------------------------------------
  function isTextEntry(t) {
    if (!t || !t.tagName) return false;
    if (t.isContentEditable) return true;
    if (t.tagName === 'TEXTAREA') return true;
    if (t.tagName === 'INPUT') {
      const type = (t.type || 'text').toLowerCase();
      return ['text', 'password', 'search', 'email', 'url', 'tel'].indexOf(type) >= 0;
    }
    return false;
  }

  document.addEventListener('keydown', (ev) => {
    if (!S.loggedIn || !S.canCommand) return;
    const space = ev.key === ' ' || ev.code === 'Space' || ev.key === 'Spacebar';
    const esc = ev.key === 'Escape' || ev.key === 'Esc';
    if (!space && !esc) return;
    if (space && isTextEntry(ev.target)) return;   // a space typed into a text field
    if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
    ev.preventDefault();                            // no click of a focused button, no scrolling
    ev.stopPropagation();
    if (ev.repeat) return;
    emergencyStop(null);
  }, true);
  document.addEventListener('keyup', (ev) => {
    if (!S.loggedIn || !S.canCommand) return;
    if ((ev.key === ' ' || ev.code === 'Space') && !isTextEntry(ev.target)) ev.preventDefault();
  }, true);

  // ---------------------------------------------------------------------------------------------

  // ---------------------------------------------------------------------------------------------
  // Rendering: one render at a time, in an animation frame, at most 10 per second
  // ---------------------------------------------------------------------------------------------
  // A change of the actuators' safe state (armed, every channel at 0, robot mode, a latch) or of
  // the session's E-stop latch or phase is drawn in the next frame, not at the next throttled render.
  function stimZero(d) { return list(d.outputs).every((o) => num(obj(o).amplitude) === 0); }
  let safetyQueued = false;
  function renderSafetyNow() {
    if (safetyQueued || document.hidden) { scheduleRender(); return; }
    safetyQueued = true;
    requestAnimationFrame(() => {
      safetyQueued = false;
      if (!B) return;
      const d = B.dirty;
      if (d.state) { d.state = false; guarded(renderState); }
      if (d.stim) { d.stim = false; guarded(renderStim); }
      if (d.robot) { d.robot = false; guarded(renderRobot); }
    });
    scheduleRender();
  }
  let renderQueued = false;
  let lastRender = -1e9;
  function scheduleRender() {
    if (renderQueued) return;
    renderQueued = true;
    const wait = Math.max(0, RENDER_MIN_MS - (performance.now() - lastRender));
    setTimeout(renderSlot, wait);
  }
  function renderSlot() {
    if (document.hidden) { renderNow(false); return; }   // no frames in a hidden tab: text only
    requestAnimationFrame(() => renderNow(true));
  }
  function renderNow(withPlots) {
    renderQueued = false;
    lastRender = performance.now();
    let again = false;
    try {
      again = render(withPlots);
    } catch (e) {
      console.error('render failed', e);
    }
    if (again) scheduleRender();
  }

  // Returns true when something is left for a later render (a plot drawn less often).
  function render(withPlots) {
    setText($('emg-points'), String(stats.emgPoints));
    if (S.overviewDirty) guarded(renderOverview);
    if (S.answers.length) guarded(renderAnswers);
    if (S.droppedDirty) guarded(renderDropped);
    if (S.errors.length) { const q = S.errors; S.errors = []; for (const t of q) logLocal('error', t); }
    if (!B) return false;
    const d = B.dirty;
    // The safety-relevant part first: the E-stop latch, the stimulator, the robot.
    if (d.state) { d.state = false; guarded(renderState); }
    if (d.stim) { d.stim = false; guarded(renderStim); }
    if (d.robot) { d.robot = false; guarded(renderRobot); }
    if (d.cal) { d.cal = false; guarded(renderCalibration); }
    const now = performance.now();
    let later = false;
    // Features, fired rules and joints: at most 5 times per second.
    if (d.features || d.rules || d.joints) {
      if (now - B.secondaryAt >= SECONDARY_MIN_MS - 8) {
        B.secondaryAt = now;
        if (d.features) { d.features = false; guarded(renderFeatures); }
        if (d.rules) { d.rules = false; guarded(renderRules); }
        if (d.joints) { d.joints = false; guarded(renderJointsTable); }
      } else later = true;
    }
    if (d.health) {
      if (d.healthNow || now - B.healthAt >= HEALTH_MIN_MS) {
        d.health = false; d.healthNow = false; B.healthAt = now;
        guarded(renderHealth);
      } else later = true;
    }
    guarded(renderLogs);
    if (withPlots && typeof window.uPlot === 'function') {
      // Each plot in a task of its own after this one: a frame that arrives meanwhile (a safe
      // status after an E-stop) is handled between two plots, not after all of them.
      const due = [];
      for (const [which, fn] of [['emg', renderEmgPlots], ['kin', renderKinPlot], ['pain', renderPainPlot]]) {
        const d = B.dirty;
        if (!d[which]) continue;
        if (now - B.plotAt[which] < PLOT_MIN_MS[which] - 8) { later = true; continue; }
        d[which] = false;
        B.plotAt[which] = now;
        due.push(fn);
      }
      const bed = B;
      const next = () => {
        const fn = due.shift();
        if (!fn) return;
        if (B === bed) guarded(fn);   // not for a bed no longer shown
        if (due.length) setTimeout(next, 0);
      };
      if (due.length) setTimeout(next, 0);
    } else if (withPlots) {
      guarded(noPlots);
    }
    return later;
  }

  function guarded(fn) {
    try { fn(); } catch (e) { console.error('render failed', e); }
  }


  function renderState() {
    const s = B.state;
    const o = B.overview;
    const phase = s ? s.phase : o && o.phase;
    const aan = s ? s.aan_state : o && o.aan_state;
    setEnum($('phase'), phase);
    setEnum($('aan-state'), aan);
    const phaseText = str(phase);
    setData($('phase'), 'phase', phaseText);
    setData(document.body, 'phase', phaseText);
    const rep = num(s ? s.repetition : o && o.repetition);
    const tot = num(s ? s.repetitions_total : o && o.repetitions_total);
    setText($('repetition'), `${Number.isFinite(rep) ? rep : '–'}/${Number.isFinite(tot) ? tot : '–'}`);
    const rem = num(s ? s.repetitions_remaining : o && o.repetitions_remaining);
    setText($('remaining'), Number.isFinite(rem) ? String(rem) : '–');
    setText($('session-time'), s ? `session ${fmt(s.session_time_s, 1)} s` : '');
    // Pain: the estimate itself while it flows, else the session state's copy.
    let pain = NaN;
    if (B.pain && Date.now() - B.painAt < 1000) pain = num(B.pain.pain);
    else if (s && num(s.pain) >= 0) pain = num(s.pain);
    else if (B.pain) pain = num(B.pain.pain);
    else if (!s && o && o.pain !== null && o.pain !== undefined) pain = num(o.pain);
    const thr = num(s ? s.pain_threshold : o && o.pain_threshold);
    setText($('pain-value'), Number.isFinite(pain) && pain >= 0 ? pain.toFixed(1) : '–');
    setText($('pain-threshold-value'), fmt(thr, 1));
    const pc = B.pain ? str(B.pain.pain_class) : '';
    setText($('pain-class'), pc ? `· ${pc.replace('PAIN_', '').toLowerCase()}` : '');
    const over = Number.isFinite(pain) && Number.isFinite(thr) && pain >= thr;
    $('pain-cell').classList.toggle('over', over);
    $('pain-cell').classList.toggle('near', !over && Number.isFinite(pain) && Number.isFinite(thr) && pain >= thr * 0.8);
    // E-stop latch.
    const est = s ? s.estop_engaged === true : o ? o.estop_engaged === true : null;
    const es = $('estop-state');
    setText(es, est === null ? '–' : est ? 'ENGAGED' : 'clear');
    setData(es, 'engaged', est === null ? 'unknown' : est ? 'true' : 'false');
    $('estop-cell').classList.toggle('engaged', est === true);
    document.body.classList.toggle('estop-engaged', est === true);
    setText($('state-reason'), s && s.reason ? str(s.reason) : '');
    setTitle(`${S.watched || ''} · ${(phaseText || '–').replace('PHASE_', '')}${est ? ' · E-STOP' : ''} – Hybrid Rehab console`);
    if (s) {
      setText($('vt-value'), fmt(s.velocity_threshold_mm_s, 0));
      setText($('tt-value'), fmt(s.wait_limit_s, 1));
      if (S.canCommand) {
        setText($('vt-inforce'), `${fmt(s.velocity_threshold_mm_s, 1)} mm/s`);
        setText($('tt-inforce'), `${fmt(s.wait_limit_s, 1)} s`);
        setText($('emg-scale-inforce'), `× ${fmt(s.emg_threshold_scale, 2)}`);
        setText($('pain-threshold-inforce'), fmt(s.pain_threshold, 1));
        setText($('stim-mode-inforce'), STIM_LABEL[s.manual_stim_mode] || (str(s.manual_stim_mode) || '–'));
        setText($('stim-activation-inforce'), s.stim_activation === 'STIM_ACTIVATION_MANUAL' ? 'manual' : s.stim_activation === 'STIM_ACTIVATION_AUTOMATIC' ? 'automatic' : '–');
        const act = $('stim-activation-select');
        if (act && !act.dataset.filled && typeof s.stim_activation === 'string' && document.activeElement !== act) {
          act.value = s.stim_activation; act.dataset.filled = '1';
        }
        fillInput('vt-input', num(s.velocity_threshold_mm_s));
        fillInput('tt-input', num(s.wait_limit_s));
        fillInput('emg-scale-input', num(s.emg_threshold_scale));
        fillInput('pain-threshold-input', num(s.pain_threshold));
        const sel = $('stim-mode-select');
        if (sel && !sel.dataset.filled && typeof s.manual_stim_mode === 'string' && STIM_LABEL[s.manual_stim_mode] && s.manual_stim_mode !== 'STIM_FES' && document.activeElement !== sel) {
          sel.value = s.manual_stim_mode; sel.dataset.filled = '1';
        }
      }
    }
  }

  function renderCalibration() {
    const c = B.calibration;
    const el = $('calibration');
    setEnum(el, c ? c.status : 'CALIBRATION_NOT_RUN');
    setData(el, 'status', c ? str(c.status) : '');
    const parts = [];
    if (c) {
      if (c.rest_valid) parts.push(`rest ${fmt(c.emg_threshold_uv, 1)} µV`);
      if (num(c.fes_amplitude_ma) > 0) parts.push(`FES ${fmt(c.fes_amplitude_ma, 1)} mA`);
      if (Array.isArray(c.attempts) && c.attempts.length) parts.push(`${c.attempts.length} attempt(s)`);
      if (c.reason) parts.push(str(c.reason));
    } else if (B.restCal) {
      parts.push(B.restCal.valid === false ? `rest invalid: ${str(B.restCal.reason)}` : `rest ${fmt(B.restCal.threshold_uv, 1)} µV`);
    }
    setText($('calibration-detail'), parts.join(' · '));
    const thr = emgThreshold();
    setText($('emg-threshold'), Number.isFinite(thr.value) ? `${thr.value.toFixed(1)} (ch ${thr.channel})` : '–');
  }

  const FEATURE_KEYS = [['rms', 'RMS'], ['ssi', 'SSI'], ['v_order', 'V-order'], ['log', 'LOG']];
  function renderFeatures() {
    const f = B.features;
    const box = $('features');
    const norm = f ? list(f.normalised).slice(0, EMG_MAX_CHANNELS) : [];
    setText($('features-calibrated'), f ? (f.calibrated ? 'calibrated' : 'not calibrated yet') : '');
    if (!norm.length) return;
    const keys = FEATURE_KEYS;
    let t = B.featTable;
    if (!t || t.n !== norm.length || !box.contains(t.table)) {
      box.textContent = '';
      const cells = [];
      const table = h('table', { class: 'data-table features-table', 'data-channels': String(norm.length) }, [
        h('thead', null, h('tr', null, [h('th', null, 'Ch')].concat(keys.map(([, l]) => h('th', null, l))).concat([h('th', null, 'RMS µV')]))),
        h('tbody', null, norm.map((_, c) => {
          const row = { bars: [], vals: [], raw: h('td', { class: 'feat-raw' }, '–') };
          cells.push(row);
          return h('tr', { 'data-channel': String(c) }, [h('td', null, String(c))]
            .concat(keys.map(([k]) => {
              const bar = h('i'), val = h('span', { class: 'feat-val' }, '–');
              row.bars.push(bar); row.vals.push(val);
              return h('td', { class: 'feat', 'data-feature': k }, [h('span', { class: 'feat-bar' }, bar), val]);
            }))
            .concat([row.raw]));
        })),
      ]);
      box.appendChild(table);
      t = B.featTable = { table, n: norm.length, cells };
    }
    norm.forEach((n, c) => {
      const row = t.cells[c];
      const o = obj(n);
      keys.forEach(([k], i) => {
        const v = num(o[k]);
        setWidth(row.bars[i], pct(Number.isFinite(v) ? v * 10 : 0));
        setText(row.vals[i], fmt(v, 1));
      });
      setText(row.raw, fmt(B.env[c], 1));
    });
  }

  function renderRules() {
    const p = B.pain;
    const ul = $('rules');
    const rules = p ? list(p.top_rules).map(obj).slice(0, 32) : [];
    rules.sort((a, b) => (num(b.strength) || 0) - (num(a.strength) || 0));
    setText($('rules-meta'), p ? `contraction ${fmt(p.contraction, 1)} · torque ${fmt(p.resistive_torque_nm, 2)} N·m · ROM ${fmt(p.range_of_motion_pct, 0)} %` : '');
    if (!rules.length) {
      const hint = p ? 'No rule fired.' : 'No estimate yet.';
      if (B.sig.rules !== hint) {
        B.sig.rules = hint;
        ul.textContent = '';
        ul.appendChild(h('li', { class: 'hint' }, hint));
      }
      return;
    }
    // The rows are kept; only their text and bars change.
    if (B.sig.rules !== 'rows' || ul.childElementCount !== rules.length) {
      B.sig.rules = 'rows';
      ul.textContent = '';
      B.ruleRows = rules.map(() => {
        const name = h('span', { class: 'rule-name' });
        const bar = barFill(0);
        const strength = h('span', { class: 'rule-strength' });
        const li = h('li', { class: 'rule' }, [name, h('span', { class: 'rule-bar' }, bar), strength]);
        ul.appendChild(li);
        return { li, name, bar, strength };
      });
    }
    rules.forEach((r, i) => {
      const row = B.ruleRows[i];
      const block = num(r.block);
      const st = num(r.strength);
      setData(row.li, 'block', String(block));
      setData(row.li, 'rule', String(num(r.rule)));
      setText(row.name, `${block === 1 ? 'contraction' : block === 2 ? 'pain' : 'block ' + block} · rule ${num(r.rule)}`);
      setWidth(row.bar, pct(Number.isFinite(st) ? st * 100 : 0));
      setText(row.strength, fmt(st, 2));
    });
  }

  function renderStim() {
    const s = B.stim;
    const body = $('stim-table').tBodies[0];
    if (s) {
      const unit = s.amplitude_unit === 'AMPLITUDE_V' ? 'V' : s.amplitude_unit === 'AMPLITUDE_MA' ? 'mA' : '';
      // The caption is built again only when what it says changes.
      const rejected = num(s.rejected_commands);
      const sig = [str(s.mode), !!s.armed, !!s.estop_latched, str(s.safe_reason), str(s.safe_cause), rejected > 0 ? rejected : 0].join('|');
      if (B.sig.stimCaption !== sig) {
        B.sig.stimCaption = sig;
        const cap = $('stim-summary');
        cap.textContent = '';
        cap.appendChild(enumNode(s.mode, 'stim-mode'));
        if (s.mode === 'STIM_PAIN_RELIEF') cap.appendChild(h('span', { class: 'stim-mode-label' }, ' (pain killer)'));
        cap.appendChild(document.createTextNode(' '));
        cap.appendChild(h('span', { class: 'flag ' + (s.armed ? 'flag-on' : 'flag-off') }, s.armed ? 'armed' : 'not armed'));
        if (s.estop_latched) cap.appendChild(h('span', { class: 'flag flag-bad' }, 'E-stop latched'));
        if (s.safe_reason) cap.appendChild(h('span', { class: 'safe-reason' }, ` safe: ${str(s.safe_reason)}`));
        if (s.safe_cause && s.safe_cause !== 'SAFE_NONE') cap.appendChild(enumNode(s.safe_cause, 'safe-cause'));
        if (rejected > 0) cap.appendChild(h('span', { class: 'safe-reason' }, ` rejected ${rejected}`));
      }
      const outs = list(s.outputs).slice(0, 64);
      const ceil = list(s.amplitude_ceiling);
      while (body.rows.length > outs.length) body.deleteRow(-1);
      for (let i = 0; i < outs.length; i++) {
        const o = obj(outs[i]);
        let row = body.rows[i];
        if (!row) { row = body.insertRow(-1); for (let k = 0; k < 5; k++) row.insertCell(-1); }
        const ch = num(o.channel);
        const c = Number.isInteger(ch) && ch >= 0 && ch < ceil.length ? ceil[ch] : ceil[i];
        const amp = num(o.amplitude);
        row.classList.toggle('active', amp > 0);
        setData(row, 'channel', String(ch));
        const cells = row.cells;
        setText(cells[0], String(Number.isFinite(ch) ? ch : i));
        setText(cells[1], `${fmt(amp, 1)} ${unit}`);
        setText(cells[2], `${fmt(o.frequency_hz, 0)} Hz`);
        setText(cells[3], `${fmt(o.pulse_width_us, 0)} µs`);
        setText(cells[4], c === undefined ? '–' : `${fmt(c, 1)} ${unit}`);
      }
    }
    const c = B.stimCommand;
    setText($('stim-command'), c ? `commanded: ${STIM_LABEL[c.mode] || str(c.mode)} · ${Array.isArray(c.channels) ? c.channels.length : 0} channel(s)${c.arm ? ' · arm' : ''} · rep ${num(c.repetition)}` : '');
  }

  function renderRobot() {
    const r = B.robot;
    const box = $('robot-state');
    if (r) {
      const rejected = num(r.rejected_commands);
      const sig = [str(r.mode), !!r.armed, !!r.at_start, !!r.at_target, !!r.estop_latched, str(r.safe_reason), str(r.safe_cause), rejected > 0 ? rejected : 0].join('|');
      if (B.sig.robot !== sig) {
        B.sig.robot = sig;
        box.textContent = '';
        const kv = (k, v) => h('div', { class: 'kv-row' }, [h('span', { class: 'kv-k' }, k), h('span', { class: 'kv-v' }, v)]);
        box.appendChild(kv('Mode', enumNode(r.mode, 'robot-mode')));
        box.appendChild(kv('Armed', h('span', { class: 'flag ' + (r.armed ? 'flag-on' : 'flag-off') }, r.armed ? 'armed' : 'not armed')));
        box.appendChild(kv('Position', `${r.at_start ? 'at start' : ''}${r.at_start && r.at_target ? ' · ' : ''}${r.at_target ? 'at target' : ''}` || 'moving'));
        if (r.estop_latched) box.appendChild(kv('E-stop', h('span', { class: 'flag flag-bad' }, 'latched')));
        if (r.safe_reason || (r.safe_cause && r.safe_cause !== 'SAFE_NONE')) {
          box.appendChild(kv('Safe', [enumNode(r.safe_cause), ` ${str(r.safe_reason)}`]));
        }
        if (rejected > 0) box.appendChild(kv('Rejected', String(rejected)));
      }
    }
    const c = B.robotCommand;
    setText($('robot-command'), c ? `commanded: ${str(c.mode).replace('ROBOT_', '')} · speed ${fmt(num(c.speed_fraction) * 100, 0)} % · resistance ${fmt(num(c.resistance_fraction) * 100, 0)} %${c.arm ? ' · arm' : ''}` : '');
  }

  function renderHealth() {
    const body = $('health-table').tBodies[0];
    const now = Date.now();
    const names = Array.from(B.health.keys()).sort();
    const shape = names.join('\n');
    if (!B.healthRows || B.healthShape !== shape) {
      // a service came or went: the rows in order (kept rows are moved, not built again)
      const old = B.healthRows || new Map();
      const rows = new Map();
      for (const name of names) {
        rows.set(name, old.get(name) || h('tr', { 'data-service': name }, [h('td', null, name), h('td'), h('td'), h('td'), h('td'), h('td')]));
      }
      for (const [name, row] of old) if (!rows.has(name)) row.remove();
      names.forEach((name, idx) => { const row = rows.get(name); if (body.rows[idx] !== row) body.insertBefore(row, body.rows[idx] || null); });
      while (body.rows.length > names.length) body.deleteRow(-1);
      B.healthRows = rows;
      B.healthShape = shape;
    }
    for (const name of names) {
      const { data, at } = B.health.get(name);
      const row = B.healthRows.get(name);
      const state = str(data.state);
      const age = now - at;
      const silent = age > HEALTH_SILENT_MS;
      const cells = row.cells;
      setEnum(cells[1], silent ? 'silent' : state);
      setClass(row, 'health-' + (silent ? 'silent' : state.replace('HEALTH_', '').toLowerCase()));
      setText(cells[2], str(data.detail));
      setText(cells[3], String(num(data.deadline_misses) || 0));
      setText(cells[4], String(num(data.samples_lost) || 0));
      setText(cells[5], ageText(age));
    }
  }

  function renderJointsTable() {
    const d = B.joint;
    if (!d) return;
    const body = $('joints-table').tBodies[0];
    const rows = list(d.joints).slice(0, KIN_MAX_JOINTS).map(obj);
    rows.push({ name: 'end effector (path)', position: num(d.end_effector_position_m), velocity: num(d.end_effector_velocity_m_s), linear: true });
    while (body.rows.length > rows.length) body.deleteRow(-1);
    rows.forEach((j, i) => {
      let row = body.rows[i];
      if (!row) { row = body.insertRow(-1); for (let k = 0; k < 5; k++) row.insertCell(-1); }
      const name = str(j.name) || `joint ${i}`;
      const lin = j.linear || isLinearJoint(name);
      const cells = row.cells;
      setText(cells[0], name);
      setText(cells[1], `${fmt(lin ? num(j.position) * 1000 : num(j.position) * 180 / Math.PI, 1)} ${lin ? 'mm' : '°'}`);
      setText(cells[2], `${fmt(lin ? num(j.velocity) * 1000 : num(j.velocity) * 180 / Math.PI, 1)} ${lin ? 'mm/s' : '°/s'}`);
      setText(cells[3], j.linear ? '' : `${fmt(j.torque_nm, 2)} ${lin ? 'N' : 'N·m'}`);
      setText(cells[4], j.linear ? '' : `${fmt(j.motor_current_a, 2)} A`);
    });
    const v = num(d.end_effector_velocity_m_s) * 1000;
    setText($('ee-velocity'), fmt(v, 0));
  }

  // ---------------------------------------------------------------------------------------------
  // Plots
  // ---------------------------------------------------------------------------------------------
  const plots = { emg: [], pain: null, kin: null };
  let resizeObserver = null;

  // Read once when a plot is made (never while the render writes elsewhere in a loop).
  function plotWidth(container) {
    const w = Math.floor(container.clientWidth || container.getBoundingClientRect().width || 600);
    return Number.isFinite(w) ? Math.max(200, Math.min(8000, w)) : 600;
  }

  function observe(container) {
    if (!resizeObserver && typeof ResizeObserver === 'function') {
      resizeObserver = new ResizeObserver((entries) => {
        for (const e of entries) {
          const raw = Math.floor(e.contentRect.width);
          if (!Number.isFinite(raw) || raw <= 0) continue;
          const w = Math.max(200, Math.min(8000, raw));
          const t = e.target;
          try {
            if (t === $('pain-plot') && plots.pain) { if (plots.pain.width !== w) plots.pain.setSize({ width: w, height: plots.pain.height }); }
            else if (t === $('kinematics-plot') && plots.kin) { if (plots.kin.width !== w) plots.kin.setSize({ width: w, height: plots.kin.height }); }
            else if (t === $('emg-plot')) for (const p of plots.emg) { if (p.u.width !== w) p.u.setSize({ width: w, height: p.u.height }); }
          } catch (err) { console.error('plot resize failed', err); }
        }
      });
    }
    if (resizeObserver) resizeObserver.observe(container);
  }

  function destroyPlot(which) {
    try {
      if (which === 'kin' && plots.kin) { plots.kin.destroy(); }
      if (which === 'pain' && plots.pain) { plots.pain.destroy(); }
      if (which === 'emg') { for (const p of plots.emg) p.u.destroy(); }
    } catch (e) { console.error('plot destroy failed', e); }
    if (which === 'kin') { if (plots.kin) $('kinematics-plot').textContent = ''; plots.kin = null; }
    if (which === 'pain') { if (plots.pain) $('pain-plot').textContent = ''; plots.pain = null; }
    if (which === 'emg') { if (plots.emg.length) $('emg-plot').textContent = ''; plots.emg = []; }
  }
  function destroyPlots() { destroyPlot('emg'); destroyPlot('pain'); destroyPlot('kin'); }

  function noPlots() {
    for (const id of ['emg-plot', 'pain-plot', 'kinematics-plot']) {
      const c = $(id);
      if (!c.querySelector('.plot-missing')) {
        c.textContent = '';
        c.appendChild(h('p', { class: 'hint plot-missing' }, 'Plots unavailable: uPlot was not loaded (/vendor/uplot/).'));
      }
    }
  }

  // The scale of an auto-ranged axis: never empty, never narrower than `floor` (units) or a
  // thousandth of its magnitude, rounded outwards to a 1-2-5 step. (uPlot's own ranging can return
  // a range of no width for a signal flat up to float noise, e.g. 1 ± 2.4e-7, and its tick loop then
  // never ends: "Invalid array length" after a frozen page.)
  function niceStep(x) {
    if (!(x > 0) || !Number.isFinite(x)) return 1;
    const p = Math.pow(10, Math.floor(Math.log10(x)));
    const f = x / p;
    return (f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10) * p;
  }
  function safeRange(dmin, dmax, floor) {
    let lo = Number.isFinite(dmin) ? dmin : NaN, hi = Number.isFinite(dmax) ? dmax : NaN;
    if (!Number.isFinite(lo) && !Number.isFinite(hi)) return [null, null];   // no data: no axis
    if (!Number.isFinite(lo)) lo = hi;
    if (!Number.isFinite(hi)) hi = lo;
    if (lo > hi) { const t = lo; lo = hi; hi = t; }
    const span = Math.max(hi - lo, floor, Math.max(Math.abs(lo), Math.abs(hi)) * 1e-3);
    const mid = (lo + hi) / 2;
    if (hi - lo < span) { lo = mid - span / 2; hi = mid + span / 2; }
    const pad = span * 0.05;
    const step = niceStep((hi - lo + 2 * pad) / 5);
    let a = Math.floor((lo - pad) / step) * step, b = Math.ceil((hi + pad) / step) * step;
    if (lo >= 0 && a < 0) a = 0;           // a non-negative signal keeps 0 as its floor
    if (!(b > a) || !Number.isFinite(a) || !Number.isFinite(b)) return [0, floor];
    return [a, b];
  }
  // Ticks of an axis, at most 100, whatever the range and the increment.
  function safeSplits(u, axisIdx, min, max, incr) {
    if (!(incr > 0) || !Number.isFinite(incr) || !Number.isFinite(min) || !Number.isFinite(max) || !(max >= min)) return [];
    if ((max - min) / incr > 100) return [min, max];
    const dec = Math.max(0, Math.min(15, 1 - Math.floor(Math.log10(incr))));
    const out = [];
    const first = Math.ceil(min / incr - 1e-9);
    for (let i = 0; i <= 100; i++) {
      const v = (first + i) * incr;
      if (v > max + incr * 1e-9) break;
      const r = Number(v.toFixed(dec));
      out.push(Object.is(r, -0) ? 0 : r);
    }
    return out;
  }

  const AXIS = { stroke: '#37474f', grid: { stroke: '#e3e7eb', width: 1 }, ticks: { stroke: '#cfd8dc', width: 1 }, font: '12px system-ui, sans-serif', splits: safeSplits };
  function relAxis() {
    return Object.assign({}, AXIS, { values: (u, splits) => splits.map((v) => (Math.abs(v) < 1e-9 ? 'now' : `${v.toFixed(Math.abs(v) < 10 && v % 1 !== 0 ? 1 : 0)} s`)) });
  }
  const autoScale = (floor) => ({ auto: true, range: (u, dmin, dmax) => safeRange(dmin, dmax, floor) });

  // Right edge of a plot: the page's estimate of the server's clock, unless the stream's own
  // timestamps are far from it (another clock), then its latest timestamp.
  function rightEdge(latest) {
    const now = serverNowS();
    if (!Number.isFinite(latest)) return now;
    return Math.abs(now - latest) < 5 ? Math.max(now, latest) : latest;
  }

  function makeEmgPlot(c, width) {
    const container = $('emg-plot');
    const holder = h('div', { class: 'emg-channel', 'data-channel': String(c) }, [h('span', { class: 'plot-tag' }, `ch ${c}`)]);
    container.appendChild(holder);
    const opts = {
      width, height: 140,
      legend: { show: false },
      cursor: { show: false },
      scales: { x: { time: false, range: () => [-EMG_WINDOW_S, 0] }, y: autoScale(1) },
      axes: [Object.assign(relAxis(), { size: 28 }), Object.assign({}, AXIS, { size: 56, space: 22, label: 'µV', labelSize: 14 })],
      series: [
        {},
        { label: 'raw', stroke: 'rgba(84,110,122,0.75)', width: 1 },
        { label: 'envelope', stroke: SERIES_COLORS[c % SERIES_COLORS.length], width: 2.5 },
        { label: 'threshold', stroke: '#d32f2f', width: 1.5, dash: [8, 5] },
      ],
      hooks: { draw: [(u) => drawTriggers(u, c)] },
    };
    const u = new window.uPlot(opts, [[], [], [], []], holder);
    return { u, channel: c };
  }

  function drawTriggers(u, c) {
    if (!B || !Number.isFinite(u._x0) || !B.triggers.length) return;
    const ctx = u.ctx;
    const top = u.bbox.top, height = u.bbox.height;
    const k = window.devicePixelRatio || 1;
    ctx.save();
    ctx.strokeStyle = '#e65100';
    ctx.fillStyle = '#e65100';
    ctx.lineWidth = 2 * k;
    for (const tr of B.triggers) {
      const ch = tr.channel < plots.emg.length ? tr.channel : 0;
      if (ch !== c) continue;
      const x = tr.t - u._x0;
      if (!(x >= -EMG_WINDOW_S && x <= 0.5)) continue;
      const px = u.valToPos(x, 'x', true);
      if (!Number.isFinite(px)) continue;
      ctx.beginPath();
      ctx.moveTo(px, top);
      ctx.lineTo(px, top + height);
      ctx.stroke();
      ctx.beginPath();
      ctx.moveTo(px - 6 * k, top);
      ctx.lineTo(px + 6 * k, top);
      ctx.lineTo(px, top + 9 * k);
      ctx.closePath();
      ctx.fill();
    }
    ctx.restore();
  }

  function renderEmgPlots() {
    const container = $('emg-plot');
    if (!B.emg.length) { if (plots.emg.length) destroyPlot('emg'); return; }
    if (plots.emg.length !== B.emg.length) {
      destroyPlot('emg');
      const w = plotWidth(container);
      for (let c = 0; c < B.emg.length; c++) plots.emg.push(makeEmgPlot(c, w));
      observe(container);
    }
    let latest = -Infinity;
    for (const r of B.emg) { const t = r.lastT(); if (t > latest) latest = t; }
    const x0 = rightEdge(Number.isFinite(latest) ? latest : NaN);
    plots.emg.forEach((p, c) => {
      p.u._x0 = x0;
      p.u.setData(B.emg[c].toData(x0, -EMG_WINDOW_S - 0.2));
    });
  }

  function renderPainPlot() {
    const container = $('pain-plot');
    if (!plots.pain) {
      container.textContent = '';
      plots.pain = new window.uPlot({
        width: plotWidth(container), height: 150,
        legend: { show: false }, cursor: { show: false },
        scales: { x: { time: false, range: () => [-PAIN_WINDOW_S, 0] }, y: { range: [0, 10] } },
        axes: [relAxis(), Object.assign({}, AXIS, { size: 40, splits: () => [0, 2, 5, 8, 10] })],
        series: [
          {},
          { label: 'pain', stroke: '#6a1b9a', width: 2.5, fill: 'rgba(106,27,154,0.08)' },
          { label: 'threshold', stroke: '#d32f2f', width: 1.5, dash: [8, 5] },
        ],
      }, [[], [], []], container);
      observe(container);
    }
    const x0 = rightEdge(B.painRing.lastT());
    plots.pain.setData(B.painRing.toData(x0, -PAIN_WINDOW_S - 1));
  }

  function renderKinPlot() {
    const container = $('kinematics-plot');
    if (!B.kinRing) return;
    if (B.kinRebuild) { B.kinRebuild = false; destroyPlot('kin'); }
    if (!plots.kin) {
      container.textContent = '';
      const series = [
        {},
        { label: 'velocity (mm/s)', stroke: '#1565c0', width: 2.5, scale: 'v' },
        { label: 'V_T (mm/s)', stroke: '#d32f2f', width: 1.5, dash: [8, 5], scale: 'v' },
      ];
      const legend = $('joint-legend');
      legend.textContent = '';
      B.kinJoints.forEach((name, i) => {
        const color = SERIES_COLORS[(i + 2) % SERIES_COLORS.length];
        series.push({ label: `${name} (${jointUnit(name)})`, stroke: color, width: 1.5, scale: 'p' });
        const sw = h('i', { class: 'sw' });
        sw.style.background = color;
        legend.appendChild(sw);
        legend.appendChild(document.createTextNode(`${name} (${jointUnit(name)}) `));
      });
      plots.kin = new window.uPlot({
        width: plotWidth(container), height: 150,
        legend: { show: false }, cursor: { show: false },
        scales: { x: { time: false, range: () => [-KIN_WINDOW_S, 0] }, v: autoScale(1), p: autoScale(1) },
        axes: [relAxis(),
          Object.assign({}, AXIS, { scale: 'v', size: 56, space: 22, label: 'mm/s', labelSize: 14 }),
          Object.assign({}, AXIS, { scale: 'p', side: 1, size: 56, space: 22, grid: { show: false }, label: '° / mm', labelSize: 14 })],
        series,
      }, [[]].concat(series.slice(1).map(() => [])), container);
      observe(container);
    }
    const x0 = rightEdge(B.kinRing.lastT());
    plots.kin.setData(B.kinRing.toData(x0, -KIN_WINDOW_S - 0.5));
  }

  // ---------------------------------------------------------------------------------------------
  // Periodic: ages, pending, a slow redraw so plots scroll when a stream stops
  // ---------------------------------------------------------------------------------------------
  setInterval(() => {
    updateReconnectText();
    const now = Date.now();
    for (const [, p] of S.pending) {
      if (!p.li.classList.contains('slow') && now - p.sentAt > PENDING_SLOW_MS) {
        p.li.classList.add('slow');
        const st = p.li.querySelector('.cmd-status');
        if (st) st.textContent = 'pending… (no answer yet)';
      }
    }
    if (B) {
      B.dirty.health = true;
      B.dirty.emg = true; B.dirty.pain = true; B.dirty.kin = B.kinRing !== null;
      scheduleRender();
    }
  }, 1000);

  // ---------------------------------------------------------------------------------------------
  // Start
  // ---------------------------------------------------------------------------------------------
  function init() {
    $('login-form').addEventListener('submit', onLoginSubmit);
    $('logout-button').addEventListener('click', logout);
    $('back-to-overview').addEventListener('click', () => showOverview(true));
    setConnected(false);
    boot();
  }

  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', init);
  else init();
})();
