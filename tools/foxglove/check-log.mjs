// Opens a contactus run log with the viewers' own libraries and decodes every message of every
// channel: `@mcap/core` (the indexed reader, every chunk's CRC checked, and the stream reader),
// `@mcap/support`'s decompressors, protobufjs on the descriptors in the file (what the
// Foxglove app does with a protobuf channel), and `@foxglove/schemas` for the field lists of
// the `foxglove.*` schemas. The input channel (no schema) is checked for its record length.
//
//   node tools/foxglove/check-log.mjs LOG.mcap [LAYOUT.json]
//
// Prints one JSON object (counts per topic, what failed) and exits 1 when anything failed:
// a message that does not decode, a schema whose fields are not Foxglove's, a log time earlier
// than the one before it (in file order or in the indexed reader's order), a layout message
// path that is not a number in the messages of its topic.
import { readFile } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
import { foxgloveMessageSchemas } from "@foxglove/schemas/internal.js";
import protobufjs from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";

// The length of an input record (`contactus_log::records::INPUT_RECORD_BYTES`), given by the caller.
const INPUT_RECORD_BYTES = Number(process.env.INPUT_RECORD_BYTES ?? NaN);
const [file, layoutFile] = process.argv.slice(2);
if (!file) {
  console.error("usage: check-log.mjs LOG.mcap [LAYOUT.json]");
  process.exit(2);
}
const bytes = new Uint8Array(await readFile(file));
const decompressHandlers = await loadDecompressHandlers();
const failures = [];
const fail = (what) => {
  if (failures.length < 50) failures.push(what);
};

// The indexed reader (what the Foxglove app uses for a file with a summary).
const readable = {
  size: async () => BigInt(bytes.length),
  read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });

const decoders = new Map();
for (const [id, channel] of reader.channelsById) {
  const schema = reader.schemasById.get(channel.schemaId);
  if (channel.schemaId === 0) {
    decoders.set(id, { topic: channel.topic, decode: (data) => ({ length: data.length }) });
    continue;
  }
  if (schema.encoding !== "protobuf" || channel.messageEncoding !== "protobuf") {
    fail(`${channel.topic}: schema ${schema.encoding}, messages ${channel.messageEncoding}: not protobuf`);
    continue;
  }
  const set = descriptor.FileDescriptorSet.decode(schema.data);
  const root = protobufjs.Root.fromDescriptor(set);
  const type = root.lookupType(schema.name);
  if (schema.name.startsWith("foxglove.")) {
    const official = foxgloveMessageSchemas[schema.name.slice("foxglove.".length)];
    if (!official) {
      fail(`${channel.topic}: ${schema.name} is not a Foxglove schema`);
    } else {
      const ours = Object.keys(type.fields).sort().join(",");
      const theirs = official.fields.map((f) => f.name).sort().join(",");
      if (ours !== theirs) fail(`${channel.topic}: ${schema.name} fields ${ours} are not Foxglove's ${theirs}`);
    }
  }
  decoders.set(id, {
    topic: channel.topic,
    decode: (data) => type.toObject(type.decode(data), { longs: Number, defaults: true, bytes: Array }),
  });
}

const topics = {};
const samples = {};
let previous = -1n;
let outOfOrder = 0;
for await (const m of reader.readMessages({ validateCrcs: true })) {
  const d = decoders.get(m.channelId);
  if (!d) continue;
  const t = (topics[d.topic] ??= { messages: 0 });
  t.messages += 1;
  if (m.logTime < previous) outOfOrder += 1;
  previous = m.logTime;
  try {
    const v = d.decode(m.data);
    if (d.topic === "/contactus/input" && v.length !== INPUT_RECORD_BYTES) {
      fail(`${d.topic}: a record of ${v.length} bytes`);
    }
    (samples[d.topic] ??= []).push(v);
    if (samples[d.topic].length > 400) samples[d.topic].shift();
  } catch (e) {
    fail(`${d.topic}: message ${t.messages} does not decode: ${e.message}`);
  }
}

// The stream reader in file order: log times never go back.
const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
stream.append(bytes);
let fileOrderBack = 0;
let last = -1n;
let streamed = 0;
for (let r; (r = stream.nextRecord()); ) {
  if (r.type !== "Message") continue;
  streamed += 1;
  if (r.logTime < last) fileOrderBack += 1;
  last = r.logTime;
}
if (!stream.done()) fail("the stream reader did not reach the end of the file");
if (outOfOrder > 0) fail(`${outOfOrder} messages earlier than the one before them (indexed reader)`);
if (fileOrderBack > 0) fail(`${fileOrderBack} messages earlier than the one before them (file order)`);

// The layout's message paths: a number in at least one message of the topic.
let paths = 0;
if (layoutFile) {
  const layout = JSON.parse(await readFile(layoutFile, "utf8"));
  for (const [id, cfg] of Object.entries(layout.configById)) {
    for (const p of cfg.paths ?? []) {
      paths += 1;
      const [, topic, path] = /^([^.]+)\.(.*)$/.exec(p.value) ?? [];
      const keys = path.replace(/\[(\d+)\]/g, ".$1").split(".");
      const found = (samples[topic] ?? []).some((v) => typeof keys.reduce((o, k) => o?.[k], v) === "number");
      if (!found) fail(`${id}: ${p.value} is not a number in any message of ${topic}`);
    }
  }
}

console.log(JSON.stringify({ topics, streamed, paths, failures }, null, 1));
process.exit(failures.length === 0 ? 0 : 1);
