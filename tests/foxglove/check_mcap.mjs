#!/usr/bin/env node
// Open an MCAP file the way Foxglove does and print what it sees, as one JSON object.
//
//   node tests/foxglove/check_mcap.mjs FILE [--field /topic.field.subfield]...
//
// Readers (pinned in package-lock.json, installed by tools/bootstrap.py with `npm ci`):
//   @mcap/core McapIndexedReader (zstd chunks through @foxglove/wasm-zstd),
//   @foxglove/rosmsg parse(text, {ros2: true}) for every ros2msg schema,
//   @foxglove/rosmsg2-serialization MessageReader for every message.
//
// Output: {file, profile, library, schemas: [{id, name, encoding, parse_error, types}],
//          topics: {topic: {schema, message_encoding, count, summary_count, decode_errors,
//                           first_decode_error, log_time_ns: [first, last], fields: {path: [v...]},
//                           missing: {path: n}, first_message}}}
// `fields` holds, for each --field of that topic, the value in every message, in file order
// (bigint -> number when exact, else string; NaN/Infinity -> "NaN"/"Infinity"/"-Infinity").
// Bad input (missing file, not an MCAP, unreadable summary): one line on stderr, exit 2.
import { open } from "node:fs/promises";

import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import * as zstd from "@foxglove/wasm-zstd";
import { McapIndexedReader } from "@mcap/core";

function fail(msg) {
  process.stderr.write(`check_mcap: error: ${String(msg).split("\n")[0]}\n`);
  process.exit(2);
}

function plain(v) {
  if (typeof v === "bigint") {
    const n = Number(v);
    return Number.isSafeInteger(n) ? n : v.toString();
  }
  if (typeof v === "number") {
    if (Number.isNaN(v)) return "NaN";
    if (!Number.isFinite(v)) return v > 0 ? "Infinity" : "-Infinity";
    return v;
  }
  if (v instanceof Uint8Array || ArrayBuffer.isView(v)) return Array.from(v, plain);
  if (Array.isArray(v)) return v.map(plain);
  if (v !== null && typeof v === "object") {
    const out = {};
    for (const [k, x] of Object.entries(v)) out[k] = plain(x);
    return out;
  }
  return v;
}

function splitPath(p) {
  // Foxglove message path "/topic.a.b": a ROS 2 topic name has no '.', so it ends at the first one
  const i = p.indexOf(".");
  if (!p.startsWith("/") || i < 0) fail(`--field ${p}: expected /topic.field[.subfield...]`);
  return [p.slice(0, i), p.slice(i + 1).split(".")];
}

const args = process.argv.slice(2);
let file = null;
const fields = {}; // topic -> [[path, parts]]
for (let i = 0; i < args.length; i++) {
  if (args[i] === "--field") {
    const p = args[++i];
    if (p === undefined) fail("--field needs a value");
    const [topic, parts] = splitPath(p);
    (fields[topic] ??= []).push([p, parts]);
  } else if (file === null) {
    file = args[i];
  } else {
    fail(`unexpected argument ${args[i]}`);
  }
}
if (file === null) fail("usage: check_mcap.mjs FILE [--field /topic.field]...");

let fh;
try {
  fh = await open(file, "r");
} catch (e) {
  fail(`${file}: ${e.code === "ENOENT" ? "file not found" : e.message}`);
}
const size = (await fh.stat()).size;
const readable = {
  size: async () => BigInt(size),
  read: async (offset, length) => {
    const buf = Buffer.alloc(Number(length));
    const { bytesRead } = await fh.read(buf, 0, Number(length), Number(offset));
    if (bytesRead !== Number(length)) throw new Error(`short read at ${offset}`);
    return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
  },
};

await zstd.isLoaded;
let reader;
try {
  reader = await McapIndexedReader.Initialize({
    readable,
    decompressHandlers: { zstd: (buf, decompressedSize) => zstd.decompress(buf, Number(decompressedSize)) },
  });
} catch (e) {
  fail(`${file}: @mcap/core cannot open it: ${e.message}`);
}

const textDecoder = new TextDecoder();
const schemas = [];
const readers = new Map(); // schema id -> MessageReader | Error
for (const [id, s] of reader.schemasById) {
  const entry = { id, name: s.name, encoding: s.encoding, parse_error: null, types: [] };
  try {
    if (s.encoding !== "ros2msg") throw new Error(`schema encoding ${s.encoding}, not ros2msg`);
    const defs = parse(textDecoder.decode(s.data), { ros2: true });
    entry.types = defs.map((d) => d.name ?? null);
    readers.set(id, new MessageReader(defs));
  } catch (e) {
    entry.parse_error = e.message;
    readers.set(id, e);
  }
  schemas.push(entry);
}

const topics = {};
const byChannel = new Map();
const counts = reader.statistics?.channelMessageCounts ?? new Map();
for (const [id, ch] of reader.channelsById) {
  const t = {
    schema: reader.schemasById.get(ch.schemaId)?.name ?? null,
    message_encoding: ch.messageEncoding,
    count: 0,
    summary_count: counts.has(id) ? Number(counts.get(id)) : null,
    decode_errors: 0,
    first_decode_error: null,
    log_time_ns: [null, null],
    fields: {},
    missing: {},
    first_message: null,
  };
  for (const [p] of fields[ch.topic] ?? []) {
    t.fields[p] = [];
    t.missing[p] = 0;
  }
  topics[ch.topic] = t;
  byChannel.set(id, { t, ch, want: fields[ch.topic] ?? [] });
}
for (const topic of Object.keys(fields)) {
  if (!(topic in topics)) fail(`${file}: --field topic ${topic} is not in the file`);
}

for await (const m of reader.readMessages()) {
  const c = byChannel.get(m.channelId);
  const { t } = c;
  t.count += 1;
  const lt = plain(m.logTime);
  if (t.log_time_ns[0] === null) t.log_time_ns[0] = lt;
  t.log_time_ns[1] = lt;
  const r = readers.get(c.ch.schemaId);
  let msg;
  try {
    if (r instanceof Error || r === undefined) throw r ?? new Error("no schema");
    if (c.ch.messageEncoding !== "cdr") throw new Error(`message encoding ${c.ch.messageEncoding}`);
    msg = r.readMessage(m.data);
  } catch (e) {
    t.decode_errors += 1;
    t.first_decode_error ??= e.message;
    continue;
  }
  if (t.first_message === null) t.first_message = plain(msg);
  for (const [p, parts] of c.want) {
    let v = msg;
    for (const k of parts) v = v?.[k];
    if (v === undefined || (v !== null && typeof v === "object" && !ArrayBuffer.isView(v))) {
      t.missing[p] += 1;
      t.fields[p].push(null);
    } else {
      t.fields[p].push(plain(v));
    }
  }
}
await fh.close();

const header = reader.header;
process.stdout.write(
  JSON.stringify({ file, profile: header.profile, library: header.library, schemas, topics }) + "\n",
);
