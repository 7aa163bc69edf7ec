// A client of the live view built on Foxglove's own protocol library (@foxglove/ws-protocol, the
// client Foxglove publishes for the Foxglove WebSocket protocol) over the `ws` WebSocket, with
// Foxglove's ROS 2 CDR reader (@foxglove/rosmsg2-serialization) for the `cdr` channels. It offers
// one subprotocol only: FoxgloveClient.SUPPORTED_SUBPROTOCOL ("foxglove.websocket.v1"), or
// --subprotocol NAME.
//
//   node client.mjs ws://127.0.0.1:8765 --topics /odom,/tf --count 10 --timeout 20
//
// Writes one JSON object per line on stdout: {"event": "open", "subprotocol"}, {"event":
// "advertise", "topic", "encoding", "schemaName"}, {"event": "message", "topic", "logTime" (ns, a
// string), "message" (a cdr channel, decoded; bigints as strings) or "base64" (any other)}, then
// {"event": "done"} once every topic has `count` messages (exit 0). A refused handshake:
// {"event": "refused", "status", "body"}, exit 3; the connection closed or the time out before:
// exit 1.
import wsProtocol from "@foxglove/ws-protocol"; // CommonJS: its default export
import rosmsg from "@foxglove/rosmsg";
import rosmsg2 from "@foxglove/rosmsg2-serialization";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const { parse } = rosmsg;
const { MessageReader } = rosmsg2;

function option(name, fallback) {
  const i = process.argv.indexOf(name);
  return i > 0 ? process.argv[i + 1] : fallback;
}

const url = process.argv[2];
const topics = new Set(option("--topics", "/odom").split(","));
const count = Number(option("--count", "1"));
const timeout = Number(option("--timeout", "20"));
const subprotocol = option("--subprotocol", FoxgloveClient.SUPPORTED_SUBPROTOCOL);

const say = (obj) =>
  process.stdout.write(
    JSON.stringify(obj, (_k, v) => (typeof v === "bigint" ? v.toString() : v)) + "\n",
  );

const ws = new WebSocket(url, [subprotocol]);
ws.on("unexpected-response", (_req, res) => {
  let body = "";
  res.on("data", (chunk) => (body += chunk));
  res.on("end", () => {
    say({ event: "refused", status: res.statusCode, body });
    process.exit(3);
  });
});
const client = new FoxgloveClient({ ws });
const channels = new Map(); // subscription id -> { topic, reader }
const received = new Map([...topics].map((t) => [t, 0]));

client.on("open", () => say({ event: "open", subprotocol: ws.protocol }));
client.on("error", (error) => say({ event: "error", message: String(error?.message ?? error) }));
client.on("close", () => {
  say({ event: "closed" });
  process.exit(1);
});
client.on("advertise", (advertised) => {
  for (const channel of advertised) {
    if (!topics.has(channel.topic)) continue;
    say({ event: "advertise", topic: channel.topic, encoding: channel.encoding,
          schemaName: channel.schemaName });
    let reader;
    if (channel.encoding === "cdr" && channel.schemaEncoding === "ros2msg") {
      reader = new MessageReader(parse(channel.schema, { ros2: true }));
    }
    const id = client.subscribe(channel.id);
    channels.set(id, { topic: channel.topic, reader });
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const channel = channels.get(subscriptionId);
  if (channel === undefined) return;
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  const out = { event: "message", topic: channel.topic, logTime: timestamp };
  if (channel.reader) out.message = channel.reader.readMessage(bytes);
  else out.base64 = Buffer.from(bytes).toString("base64");
  say(out);
  received.set(channel.topic, received.get(channel.topic) + 1);
  if ([...received.values()].every((n) => n >= count)) {
    say({ event: "done" });
    ws.close();
    process.exit(0);
  }
});
setTimeout(() => {
  say({ event: "timeout", received: Object.fromEntries(received) });
  process.exit(1);
}, timeout * 1000);
