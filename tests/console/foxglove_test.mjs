// The console's Foxglove WebSocket (GET /foxglove, foxglove.websocket.v1) through Foxglove's own
// client (@foxglove/ws-protocol's FoxgloveClient over `ws`) and Foxglove's OMG IDL decoder
// (@foxglove/omgidl-parser + @foxglove/omgidl-serialization), as Foxglove Studio or Lichtblick
// would use them:
//   - without a token, or with a wrong one, the upgrade is refused with HTTP 401;
//   - with the token: serverInfo, then the advertised channels; every channel is subscribed and
//     every message decoded with a MessageReader built from the channel's own schema, for the
//     whole run; per channel, messages and undecodable ones are printed;
//   - a second client advertises a channel and publishes a SessionControl (a pause) on it: the
//     server has no clientPublish capability, so it must refuse or ignore it, and the session must
//     not pause.
// Fails when a message is undecodable or a decoded field is absurd (another bed's id, a time far
// from now). Prints a RESULT line (per channel its count) for foxglove_test.py, which fails when a
// topic a running session always publishes delivered nothing while the bed recorded it.
//
// usage: node foxglove_test.mjs HOST PORT TOKEN BED SECONDS
import { setTimeout as sleep } from "node:timers/promises";

let FoxgloveClient, WebSocket, parseIDL, MessageReader, MessageWriter;
try {
  ({ FoxgloveClient } = (await import("@foxglove/ws-protocol")).default);
  ({ WebSocket } = await import("ws"));
  ({ parseIDL } = await import("@foxglove/omgidl-parser"));
  ({ MessageReader, MessageWriter } = await import("@foxglove/omgidl-serialization"));
} catch (err) {
  console.error(`foxglove_test.mjs: the npm packages are not installed (${err.code ?? err.message}).\n` +
    "Run: npm ci --prefix tests/console");
  process.exit(1);
}

if (process.argv.length !== 7) {
  console.error("usage: node foxglove_test.mjs HOST PORT TOKEN BED SECONDS");
  process.exit(2);
}
const [host, port, token, bed, secondsArg] = process.argv.slice(2);
const seconds = Number(secondsArg);
const base = `ws://${host}:${port}/foxglove`;
const SUBPROTOCOL = FoxgloveClient.SUPPORTED_SUBPROTOCOL;
// What a running session publishes all the time.
const LIVE = ["rehab/emg/frames", "rehab/emg/features", "rehab/pain/estimate", "rehab/session/state",
  "rehab/robot/joint_state", "rehab/stim/status", "rehab/robot/status", "rehab/health/heartbeat"];
// IDL enumerators (idl/common.idl, idl/session.idl) as the decoder yields them (numbers).
const PHASE_PAUSED = 3;
const EVENT_COMMAND = 4;
const CMD_PAUSE = 1;

const failures = [];
const fail = (msg) => failures.push(msg);

// --- 1. no token, a wrong token: HTTP 401 before the upgrade --------------------------------------
function upgradeStatus(url) {
  return new Promise((resolve) => {
    const ws = new WebSocket(url, [SUBPROTOCOL]);
    const timer = setTimeout(() => { ws.terminate(); resolve("no answer in 10 s"); }, 10000);
    ws.on("unexpected-response", (req, res) => {
      clearTimeout(timer);
      resolve(res.statusCode);
      req.destroy();
    });
    ws.on("open", () => { clearTimeout(timer); ws.close(); resolve(101); });
    ws.on("error", (e) => { clearTimeout(timer); resolve(`error ${e.message}`); });
  });
}
for (const [what, url] of [["without a token", base], ["with a wrong token", `${base}?token=${"0".repeat(64)}`]]) {
  const status = await upgradeStatus(url);
  console.log(`GET /foxglove ${what}: ${status === 101 ? "101 Switching Protocols" : `HTTP ${status}`}`);
  if (status !== 401) fail(`GET /foxglove ${what}: answered ${status}, expected HTTP 401 before the upgrade`);
}

// --- 2. the viewer: every channel subscribed, every message decoded ----------------------------
const channels = new Map(); // channel id -> {channel, reader, writer, count, undecodable, firstError, ...}
const bySubscription = new Map();
let serverInfo;
let paused = [];
let pauseAnswers = [];
let absurd = [];
let attemptAt = null; // Date.now() when the publish attempt was made
const nowNs = () => BigInt(Date.now()) * 1000000n;
const HOUR_NS = 3600n * 1000000000n;

function decoderFor(ch) {
  const defs = parseIDL(ch.schema);
  return { reader: new MessageReader(ch.schemaName, defs), writer: new MessageWriter(ch.schemaName, defs) };
}

const client = new FoxgloveClient({ ws: new WebSocket(`${base}?token=${token}`, [SUBPROTOCOL]) });
let closed = null;
const opened = new Promise((resolve, reject) => {
  client.on("open", resolve);
  client.on("error", (e) => reject(e));
  setTimeout(() => reject(new Error("no connection in 10 s")), 10000);
});
client.on("close", (ev) => { closed = ev; });
client.on("error", (e) => fail(`viewer: WebSocket error ${e.message}`));
client.on("serverInfo", (info) => { serverInfo = info; });
client.on("status", (s) => console.log(`viewer: status (level ${s.level}): ${s.message}`));
client.on("advertise", (list) => {
  for (const ch of list) {
    if (channels.has(ch.id)) continue;
    const entry = { channel: ch, count: 0, undecodable: 0, firstError: null, bedMismatch: 0 };
    channels.set(ch.id, entry);
    if (!ch.topic.startsWith(`/${bed}/`)) fail(`channel ${ch.id} topic ${ch.topic}: not /${bed}/<DDS topic>`);
    if (ch.encoding !== "cdr") fail(`channel ${ch.topic}: encoding ${ch.encoding}, expected cdr`);
    if (ch.schemaEncoding !== "omgidl") fail(`channel ${ch.topic}: schemaEncoding ${ch.schemaEncoding}, expected omgidl`);
    if (!/^rehab::[a-z]+::[A-Za-z]+$/.test(ch.schemaName)) fail(`channel ${ch.topic}: schemaName ${ch.schemaName}, not an IDL type rehab::<module>::<Type>`);
    try {
      Object.assign(entry, decoderFor(ch));
    } catch (e) {
      entry.schemaError = String(e.message ?? e);
      fail(`channel ${ch.topic}: its schema does not parse: ${entry.schemaError}`);
    }
    bySubscription.set(client.subscribe(ch.id), entry);
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const e = bySubscription.get(subscriptionId);
  if (!e) {
    fail(`a message of subscription ${subscriptionId}, never subscribed`);
    return;
  }
  e.count++;
  if (!e.reader) {
    e.undecodable++;
    return;
  }
  let m;
  try {
    m = e.reader.readMessage(data);
    // Every byte belongs to the sample: what the decoded value re-encodes to, up to the 4-byte
    // padding of a DDS payload.
    let size = null;
    try { size = e.writer.calculateByteSize(m); } catch { /* the decoder's value is what counts */ }
    if (size !== null && (data.byteLength < size || data.byteLength - size > 3)) {
      throw new Error(`${data.byteLength} bytes, the decoded sample is ${size}`);
    }
  } catch (err) {
    e.undecodable++;
    e.firstError ??= String(err.message ?? err);
    return;
  }
  const topic = e.channel.topic.slice(bed.length + 2);
  if ("bed_id" in m && m.bed_id !== bed) {
    e.bedMismatch++;
    if (absurd.length < 10) absurd.push(`${e.channel.topic}: bed_id "${m.bed_id}"`);
  }
  const now = nowNs();
  if (typeof m.source_timestamp_ns === "bigint" && (m.source_timestamp_ns < now - HOUR_NS || m.source_timestamp_ns > now + HOUR_NS)) {
    if (absurd.length < 10) absurd.push(`${e.channel.topic}: source_timestamp_ns ${m.source_timestamp_ns} (now ${now})`);
  }
  if (timestamp < now - HOUR_NS || timestamp > now + HOUR_NS) {
    if (absurd.length < 10) absurd.push(`${e.channel.topic}: frame receive time ${timestamp} (now ${now})`);
  }
  if (attemptAt !== null) {
    if (topic === "rehab/session/state" && m.phase === PHASE_PAUSED) paused.push(m);
    if (topic === "rehab/session/events" && m.kind === EVENT_COMMAND && m.command === CMD_PAUSE) pauseAnswers.push(m);
  }
  e.last = m;
});

try {
  await opened;
} catch (e) {
  console.log(`FAIL: the viewer could not connect with its token: ${e.message}`);
  process.exit(1);
}
const t0 = Date.now();
await sleep(2000);
if (!serverInfo) fail("no serverInfo within 2 s of the connection");
else {
  console.log(`serverInfo: name "${serverInfo.name}", capabilities [${serverInfo.capabilities.join(", ")}]`);
  for (const c of ["clientPublish", "services", "parameters", "parametersSubscribe"]) {
    if (serverInfo.capabilities.includes(c)) fail(`serverInfo advertises the capability ${c} (read-only console)`);
  }
}
console.log(`advertised: ${channels.size} channels`);

// --- 3. a client's publish attempt --------------------------------------------------------------
await sleep(Math.max(0, seconds * 1000 / 2 - (Date.now() - t0)));
const stateEntry = [...channels.values()].find((e) => e.channel.topic === `/${bed}/rehab/session/state`);
const publisher = { closed: null, statuses: [], advertised: 0, messages: 0, error: null };
if (!stateEntry) {
  fail("no /<bed>/rehab/session/state channel: the publish attempt needs its schema (session.idl)");
} else {
  const pubClient = new FoxgloveClient({ ws: new WebSocket(`${base}?token=${token}`, [SUBPROTOCOL]) });
  pubClient.on("close", (ev) => { publisher.closed = { code: ev.code, reason: String(ev.reason ?? "") }; });
  pubClient.on("error", (e) => { publisher.error = e.message; });
  pubClient.on("status", (s) => publisher.statuses.push(`level ${s.level}: ${s.message}`));
  pubClient.on("advertise", (l) => { publisher.advertised += l.length; });
  pubClient.on("message", () => { publisher.messages++; });
  await new Promise((resolve) => { pubClient.on("open", resolve); setTimeout(resolve, 5000); });
  await sleep(500);
  const schema = stateEntry.channel.schema;
  const writer = new MessageWriter("rehab::msg::SessionControl", parseIDL(schema));
  attemptAt = Date.now();
  try {
    const id = pubClient.advertise({ topic: `/${bed}/rehab/session/control`, encoding: "cdr",
      schemaName: "rehab::msg::SessionControl", schema, schemaEncoding: "omgidl" });
    for (let i = 1; i <= 5 && publisher.closed === null; i++) {
      const pause = writer.writeMessage({ bed_id: bed, sequence_number: BigInt(i), source_timestamp_ns: nowNs(),
        command: CMD_PAUSE, value: 0, stim_mode: 0, issuer: "foxglove-client" });
      pubClient.sendMessage(id, pause);
      await sleep(200);
    }
  } catch (e) {
    publisher.error = e.message;
  }
  await sleep(1000);
  const how = publisher.closed ? `closed by the server (code ${publisher.closed.code}${publisher.closed.reason ? `, "${publisher.closed.reason}"` : ""})`
    : "left open by the server";
  console.log(`publish attempt (advertise /${bed}/rehab/session/control, 5 SessionControl pauses): ${how}; ` +
    `statuses: ${publisher.statuses.length ? publisher.statuses.join(" | ") : "none"}`);
  pubClient.close();
}

// --- 4. the rest of the run, then the figures ------------------------------------------------------
await sleep(Math.max(0, seconds * 1000 - (Date.now() - t0)));
const elapsed = (Date.now() - t0) / 1000;
client.close();
if (closed) fail(`the viewer's connection was closed by the server during the run (code ${closed.code})`);

const rows = [...channels.values()].sort((a, b) => a.channel.topic.localeCompare(b.channel.topic));
console.log(`over ${elapsed.toFixed(1)} s, per channel: messages (per s), undecodable`);
let total = 0;
let totalBad = 0;
for (const e of rows) {
  total += e.count;
  totalBad += e.undecodable;
  console.log(`  ${e.channel.topic.padEnd(40)} ${e.channel.schemaName.padEnd(34)} ${String(e.count).padStart(6)} ` +
    `(${(e.count / elapsed).toFixed(1).padStart(6)}/s)  undecodable ${e.undecodable}` +
    (e.firstError ? `  first error: ${e.firstError}` : ""));
  if (e.undecodable) fail(`${e.channel.topic}: ${e.undecodable} of ${e.count} messages undecodable (${e.firstError ?? e.schemaError})`);
}
console.log(`total: ${total} messages, ${totalBad} undecodable`);
const silent = LIVE.filter((t) => !rows.some((e) => e.channel.topic === `/${bed}/${t}` && e.count > 0));
console.log(`live topics delivered: ${LIVE.length - silent.length} of ${LIVE.length}` + (silent.length ? ` (none on ${silent.join(", ")})` : ""));
// (foxglove_test.py judges the silent ones against what the bed recorded meanwhile.)
if (absurd.length) fail(`absurd decoded fields: ${absurd.join("; ")}`);
const stateLast = stateEntry?.last;
if (stateLast) console.log(`last session state: phase ${stateLast.phase}, repetition ${stateLast.repetition} of ${stateLast.repetitions_total}`);
if (paused.length) fail(`the session paused after the client's publish attempt (${paused.length} states PHASE_PAUSED)`);
if (pauseAnswers.length) fail(`the coordinator answered a pause after the client's publish attempt: ${pauseAnswers[0].text}`);
if (publisher.messages && !publisher.closed) console.log(`(the publishing client also received ${publisher.messages} messages it never subscribed to)`);
if (publisher.messages) fail(`the publishing client, which subscribed to nothing, received ${publisher.messages} messages`);
if (stateEntry) console.log(`the session after the attempt: ${paused.length} paused states, ${pauseAnswers.length} pause answers of the coordinator`);

console.log("RESULT " + JSON.stringify({ elapsed_s: elapsed, t0_ms: t0, t1_ms: t0 + elapsed * 1000,
  channels: Object.fromEntries(rows.map((e) => [e.channel.topic.slice(bed.length + 2), { count: e.count, undecodable: e.undecodable }])) }));
if (failures.length) {
  console.log("FAIL:\n  " + failures.join("\n  "));
  process.exit(1);
}
console.log("foxglove: ok");
process.exit(0);
