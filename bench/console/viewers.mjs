// N viewers of the console's /ws (subprotocol rehab.console.v1), each watching BED, in one process
// (`ws` from tests/console/node_modules). Prints "ready" once every viewer has its hello and has
// sent its watch, then counts until it reads "stop" on stdin (or SIGTERM), and prints one JSON
// line: per viewer the messages and bytes received, `dropped` notices, and the end-to-end latency
// of every robot status sample (its source_timestamp_ns, CLOCK_REALTIME when the robot bridge
// wrote it, to the wall clock at this client's receipt; same host, same clock). The console sends
// the latest status at most every 33 ms (docs/console.md), so that wait is part of the figure;
// heartbeats, thinned to 500 ms, would measure the thinning.
//
// usage: node viewers.mjs URL_WS TOKEN BED N
import { createRequire } from "node:module";
import { fileURLToPath } from "node:url";
import path from "node:path";
import readline from "node:readline";

const here = path.dirname(fileURLToPath(import.meta.url));
const require = createRequire(path.join(here, "..", "..", "tests", "console", "package.json"));
let WebSocket;
try {
  WebSocket = require("ws");
} catch (err) {
  console.error(`viewers.mjs: ws is not installed (${err.code ?? err.message}); npm ci --prefix tests/console`);
  process.exit(1);
}
const [url, token, bed, nArg] = process.argv.slice(2);
const N = Number(nArg);
if (!url || !token || !bed || !(N >= 1)) {
  console.error("usage: node viewers.mjs URL_WS TOKEN BED N");
  process.exit(2);
}

// Wall clock in ns (as a float; sub-microsecond resolution is not claimed).
const wallNs = () => (performance.timeOrigin + performance.now()) * 1e6;
let counting = false;
const viewers = [];
for (let i = 0; i < N; i++) {
  const v = { messages: 0, bytes: 0, samples: 0, emg: 0, overview: 0, dropped: 0, droppedNotices: 0, latenciesMs: [],
    hello: false, closed: null, errors: 0 };
  const ws = new WebSocket(`${url}?token=${token}`, ["rehab.console.v1"]);
  v.ws = ws;
  ws.on("message", (data, isBinary) => {
    const t = wallNs();
    if (isBinary) return;
    const text = data.toString();
    let m;
    try {
      m = JSON.parse(text);
    } catch {
      v.errors++;
      return;
    }
    if (m.type === "hello") {
      v.hello = true;
      ws.send(JSON.stringify({ type: "watch", bed }));
      return;
    }
    if (!counting) return;
    v.messages++;
    v.bytes += text.length;
    if (m.type === "sample") {
      v.samples++;
      if (m.topic === "rehab/robot/status" && m.data && m.data.source_timestamp_ns) {
        v.latenciesMs.push((t - Number(m.data.source_timestamp_ns)) / 1e6);
      }
    } else if (m.type === "emg") v.emg++;
    else if (m.type === "overview") v.overview++;
    else if (m.type === "dropped") {
      v.droppedNotices++;
      v.dropped += m.count;
    }
  });
  ws.on("close", (code) => { v.closed = code; });
  ws.on("error", () => { v.errors++; });
  viewers.push(v);
}

const started = Date.now();
while (!viewers.every((v) => v.hello)) {
  if (Date.now() - started > 20000 || viewers.some((v) => v.closed !== null)) {
    console.log(JSON.stringify({ error: `only ${viewers.filter((v) => v.hello).length} of ${N} viewers got their hello` }));
    process.exit(1);
  }
  await new Promise((r) => setTimeout(r, 20));
}
// Let every viewer's watch take effect before counting.
await new Promise((r) => setTimeout(r, 1000));
counting = true;
const t0 = Date.now();
console.log("ready");

let done = false;
const finish = () => {
  if (done) return;
  done = true;
  counting = false;
  const seconds = (Date.now() - t0) / 1000;
  const out = viewers.map(({ ws, ...v }) => v);
  console.log(JSON.stringify({ seconds, viewers: out }));
  for (const v of viewers) v.ws.close();
  setTimeout(() => process.exit(0), 200);
};
process.on("SIGTERM", finish);
readline.createInterface({ input: process.stdin }).on("line", (l) => { if (l.trim() === "stop") finish(); });
