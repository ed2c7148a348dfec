// Watches a `contactus run --live` as the Foxglove app does: `@foxglove/ws-protocol`'s
// FoxgloveClient (over the `ws` package) connects, lists the advertised channels, subscribes to
// every one, and decodes each message it receives with protobufjs on the channel's advertised
// schema (a base64 FileDescriptorSet).
//
//   node tools/foxglove/watch-live.mjs ws://127.0.0.1:8765 [SECONDS]
//
// Watches for SECONDS (default 3), or until the server closes the connection (the run ended).
// Prints one JSON object: per topic its schema name, the messages received and decoded, the
// span of their live timestamps (s) and one decoded message; the failures. Exits 1 when
// anything failed (no connection, a message that does not decode, a channel without a schema).
import wsProtocol from "@foxglove/ws-protocol"; // CommonJS: no named exports in node 20
import WebSocket from "ws";
import protobufjs from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";

const { FoxgloveClient } = wsProtocol;

const [url, secondsArg] = process.argv.slice(2);
if (!url) {
  console.error("usage: watch-live.mjs ws://HOST:PORT [SECONDS]");
  process.exit(2);
}
const seconds = Number(secondsArg ?? 3);
const failures = [];
const fail = (what) => {
  if (failures.length < 50) failures.push(what);
};
const topics = {};
const bySubscription = new Map();
let serverName = null;

// The Foxglove SDK's server speaks `foxglove.sdk.v1` (v1.1 has a schema table this client
// does not know): the ws-protocol messages with inline schemas, what FoxgloveClient reads.
const client = new FoxgloveClient({ ws: new WebSocket(url, ["foxglove.sdk.v1"]) });
client.on("error", (e) => fail(`connection: ${e?.message ?? e}`));
client.on("serverInfo", (info) => {
  serverName = info.name;
});
client.on("advertise", (channels) => {
  for (const ch of channels) {
    const t = (topics[ch.topic] = {
      schemaName: ch.schemaName,
      encoding: ch.encoding,
      schemaEncoding: ch.schemaEncoding ?? null,
      messages: 0,
      decoded: 0,
      firstS: null,
      lastS: null,
      example: null,
    });
    let type = null;
    try {
      const set = descriptor.FileDescriptorSet.decode(Buffer.from(ch.schema, "base64"));
      type = protobufjs.Root.fromDescriptor(set).lookupType(ch.schemaName);
    } catch (e) {
      fail(`${ch.topic}: schema ${ch.schemaName} does not load: ${e.message}`);
    }
    bySubscription.set(client.subscribe(ch.id), { topic: ch.topic, t, type });
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const sub = bySubscription.get(subscriptionId);
  if (!sub) {
    fail(`a message for subscription ${subscriptionId}, never made`);
    return;
  }
  const { t, type, topic } = sub;
  t.messages += 1;
  const s = Number(timestamp) * 1e-9;
  t.firstS ??= s;
  t.lastS = s;
  if (!type) return;
  try {
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    const msg = type.toObject(type.decode(bytes), { longs: Number, bytes: String, defaults: false });
    t.decoded += 1;
    if (t.example === null) {
      // Large fields (image pixels) shortened: the summary is for reading.
      t.example = JSON.parse(
        JSON.stringify(msg, (_, v) => (typeof v === "string" && v.length > 80 ? `${v.slice(0, 80)}...` : v)),
      );
    }
  } catch (e) {
    fail(`${topic}: a message does not decode as ${t.schemaName}: ${e.message}`);
  }
});

let closed = false;
await new Promise((resolve) => {
  setTimeout(resolve, seconds * 1000);
  client.on("close", () => {
    closed = true;
    resolve();
  });
});
if (!closed) client.close();
if (Object.keys(topics).length === 0) fail("no channel advertised");
console.log(JSON.stringify({ url, server: serverName, seconds, closedByServer: closed, topics, failures }, null, 1));
process.exit(failures.length > 0 ? 1 : 0);
