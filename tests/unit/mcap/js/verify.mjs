// Independent reader: decodes the project's recordings with the reference MCAP library
// (@mcap/core, with @mcap/support's zstd/lz4) and the reference OMG IDL CDR decoder
// (@foxglove/omgidl-serialization), and checks each channel's message count and sampled field
// values against expected.json written by the C++ side from what it published.
//
// usage: node verify.mjs EXPECTED_JSON
import { readFile, open } from "node:fs/promises";

let McapIndexedReader, McapStreamReader, loadDecompressHandlers, parseIDL, MessageReader;
try {
  ({ McapIndexedReader, McapStreamReader } = await import("@mcap/core"));
  ({ loadDecompressHandlers } = await import("@mcap/support"));
  ({ parseIDL } = await import("@foxglove/omgidl-parser"));
  ({ MessageReader } = await import("@foxglove/omgidl-serialization"));
} catch (err) {
  console.error(
    `verify.mjs: the npm packages are not installed (${err.code ?? err.message}).\n` +
      "Run: npm ci --prefix tests/unit/mcap/js",
  );
  process.exit(1);
}

if (process.argv.length !== 3) {
  console.error("usage: node verify.mjs EXPECTED_JSON");
  process.exit(2);
}

const expected = JSON.parse(await readFile(process.argv[2], "utf8"));
const decompressHandlers = await loadDecompressHandlers();
let passed = 0;
let failed = 0;

function check(ok, what) {
  if (ok) {
    passed++;
  } else {
    failed++;
    console.error(`FAIL ${what}`);
  }
}

// Brings a decoded value into expected.json's conventions: BigInt as decimal string, typed arrays
// as plain arrays.
function normalise(v) {
  if (typeof v === "bigint") return v.toString();
  if (ArrayBuffer.isView(v)) return Array.from(v, normalise);
  if (Array.isArray(v)) return v.map(normalise);
  if (v !== null && typeof v === "object") {
    const out = {};
    for (const [k, x] of Object.entries(v)) out[k] = normalise(x);
    return out;
  }
  return v;
}

// Numbers match exactly, or as float32 (the C++ side prints floats as their shortest decimal).
function differences(actual, want, path, out) {
  if (typeof want === "number" && typeof actual === "number") {
    if (actual !== want && Math.fround(actual) !== Math.fround(want)) {
      out.push(`${path}: ${actual} != ${want}`);
    }
  } else if (Array.isArray(want)) {
    if (!Array.isArray(actual) || actual.length !== want.length) {
      out.push(`${path}: length ${actual?.length} != ${want.length}`);
      return;
    }
    want.forEach((w, i) => differences(actual[i], w, `${path}[${i}]`, out));
  } else if (want !== null && typeof want === "object") {
    if (actual === null || typeof actual !== "object") {
      out.push(`${path}: not an object`);
      return;
    }
    const keys = new Set([...Object.keys(want), ...Object.keys(actual)]);
    for (const k of keys) differences(actual[k], want[k], path ? `${path}.${k}` : k, out);
  } else if (actual !== want) {
    out.push(`${path}: ${JSON.stringify(actual)} != ${JSON.stringify(want)}`);
  }
}

class FileReadable {
  constructor(handle, size) {
    this.handle = handle;
    this.fileSize = size;
  }
  async size() {
    return this.fileSize;
  }
  async read(offset, length) {
    const buf = new Uint8Array(Number(length));
    await this.handle.read(buf, 0, buf.length, Number(offset));
    return buf;
  }
}

function makeDecoders(schemas, channels) {
  const byChannel = new Map();
  for (const ch of channels.values()) {
    const schema = schemas.get(ch.schemaId);
    if (!schema || schema.encoding !== "omgidl" || ch.messageEncoding !== "cdr") continue;
    const defs = parseIDL(new TextDecoder().decode(schema.data));
    byChannel.set(ch.id, { topic: ch.topic, schema: schema.name, reader: new MessageReader(schema.name, defs) });
  }
  return byChannel;
}

function checkChannels(label, decoded, fileSpec) {
  for (const [topic, spec] of Object.entries(fileSpec.channels)) {
    const got = decoded.get(topic) ?? { count: 0, messages: new Map(), schema: undefined };
    check(got.schema === spec.schema, `${label} ${topic}: schema ${got.schema} != ${spec.schema}`);
    check(got.count === spec.count, `${label} ${topic}: ${got.count} messages, expected ${spec.count}`);
    if (spec.min_count !== undefined) {
      check(got.count >= spec.min_count,
        `${label} ${topic}: ${got.count} messages, fewer than the ${spec.min_count} reported durable`);
    }
    for (const sample of spec.samples) {
      const m = got.messages.get(sample.index);
      if (!m) {
        check(false, `${label} ${topic}: message #${sample.index} missing`);
        continue;
      }
      check(m.sequence === sample.sequence, `${label} ${topic} #${sample.index}: sequence ${m.sequence}`);
      const diffs = [];
      differences(normalise(m.value), sample.value, "", diffs);
      check(diffs.length === 0, `${label} ${topic} #${sample.index}: ${diffs.slice(0, 5).join("; ")}`);
    }
  }
}

function collector(fileSpec) {
  const decoded = new Map();
  const wanted = new Map();
  for (const [topic, spec] of Object.entries(fileSpec.channels)) {
    wanted.set(topic, new Set(spec.samples.map((s) => s.index)));
  }
  return {
    decoded,
    add(decoder, msg) {
      let entry = decoded.get(decoder.topic);
      if (!entry) {
        entry = { count: 0, messages: new Map(), schema: decoder.schema };
        decoded.set(decoder.topic, entry);
      }
      // Every message is decoded, not only the sampled ones: each must parse.
      const value = decoder.reader.readMessage(msg.data);
      if (wanted.get(decoder.topic)?.has(entry.count)) {
        entry.messages.set(entry.count, { sequence: msg.sequence, value });
      }
      entry.count++;
    },
  };
}

async function verifyIndexed(fileSpec) {
  const label = `${fileSpec.path} (indexed)`;
  const handle = await open(fileSpec.path, "r");
  try {
    const size = BigInt((await handle.stat()).size);
    const reader = await McapIndexedReader.Initialize({
      readable: new FileReadable(handle, size),
      decompressHandlers,
    });
    const decoders = makeDecoders(reader.schemasById, reader.channelsById);
    const c = collector(fileSpec);
    for await (const msg of reader.readMessages({ validateCrcs: true })) {
      const d = decoders.get(msg.channelId);
      if (d) c.add(d, msg);
    }
    checkChannels(label, c.decoded, fileSpec);
    for (const [name, entries] of Object.entries(fileSpec.metadata ?? {})) {
      const found = [];
      for await (const m of reader.readMetadata({ name })) found.push(m);
      check(found.length === 1, `${label}: metadata '${name}' found ${found.length} times`);
      for (const [k, v] of Object.entries(entries)) {
        check(found[0]?.metadata.get(k) === v, `${label}: metadata ${name}.${k}`);
      }
    }
    const stats = reader.statistics;
    const total = Object.values(fileSpec.channels).reduce((a, s) => a + s.count, 0);
    check(stats !== undefined && Number(stats.messageCount) === total,
      `${label}: statistics message count ${stats?.messageCount} != ${total}`);
  } finally {
    await handle.close();
  }
}

// Streaming pass: reads records in order (checking chunk CRCs); for a file cut short it reads
// everything complete and reports the file as not done.
async function verifyStream(fileSpec) {
  const label = `${fileSpec.path} (stream)`;
  const bytes = new Uint8Array(await readFile(fileSpec.path));
  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(bytes);
  const schemas = new Map();
  const channels = new Map();
  let decoders = new Map();
  const c = collector(fileSpec);
  const metadata = new Map();
  let sawFooter = false;
  for (let rec; (rec = stream.nextRecord()); ) {
    if (rec.type === "Schema") schemas.set(rec.id, rec);
    if (rec.type === "Channel") {
      channels.set(rec.id, rec);
      decoders = makeDecoders(schemas, channels);
    }
    if (rec.type === "Metadata") metadata.set(rec.name, rec.metadata);
    if (rec.type === "Footer") sawFooter = true;
    if (rec.type === "Message") {
      const d = decoders.get(rec.channelId);
      if (d) c.add(d, rec);
    }
  }
  check(sawFooter === fileSpec.complete && stream.done() === fileSpec.complete,
    `${label}: footer ${sawFooter}, done ${stream.done()}, expected complete=${fileSpec.complete}`);
  checkChannels(label, c.decoded, fileSpec);
  for (const [name, entries] of Object.entries(fileSpec.metadata ?? {})) {
    for (const [k, v] of Object.entries(entries)) {
      check(metadata.get(name)?.get(k) === v, `${label}: metadata ${name}.${k}`);
    }
  }
}

for (const fileSpec of expected.files) {
  try {
    await verifyStream(fileSpec);
    if (fileSpec.complete) await verifyIndexed(fileSpec);
  } catch (err) {
    check(false, `${fileSpec.path}: ${err.stack ?? err}`);
  }
}
console.log(`independent reader: ${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
