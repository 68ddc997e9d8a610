// A scripted Foxglove WebSocket client for the tests and the bench, built only from the official
// client library (@foxglove/ws-protocol's FoxgloveClient) and Foxglove's own ROS 2 decoders
// (@foxglove/rosmsg parses the channels' ros2msg schemas, @foxglove/rosmsg2-serialization reads
// and writes the CDR). Nothing here knows the jlo messages: it decodes with what the server sent.
//
//   node client.mjs ws://127.0.0.1:8765 '<plan JSON>'
//
// The plan: {"subprotocols": [...], "steps": [{"op": ...}, ...]}. Every event is one JSON line on
// stdout ({"event": ...}); a step that times out prints {"event": "timeout", ...} and exits 3.
// A "subscribe" step with "follow": true follows its topic to the channel the server advertises
// for it next (after its publishers went and came back, e.g. the next run of an experiment) and
// keeps that channel's messages from the start, so the messages kept are consecutive ones of one
// channel ({"event": "resubscribed", "topic", "dropped": the messages kept before}).
import wsProtocol from "@foxglove/ws-protocol";
import rosmsg from "@foxglove/rosmsg";
import serialization from "@foxglove/rosmsg2-serialization";
import WebSocket from "ws";
import { createInterface } from "node:readline";

const { FoxgloveClient } = wsProtocol;
const { parse } = rosmsg;
const { MessageReader, MessageWriter } = serialization;

const [url, planText] = process.argv.slice(2);
const plan = JSON.parse(planText ?? "{}");
const out = (o) =>
  process.stdout.write(JSON.stringify(o, (_k, v) =>
    typeof v === "bigint" ? v.toString() : ArrayBuffer.isView(v) ? Array.from(v) : v) + "\n");

const ws = new WebSocket(url, plan.subprotocols ?? ["foxglove.sdk.v1"]);
const client = new FoxgloveClient({ ws });
const channels = new Map(); // id -> channel
const services = new Map(); // name -> service
const readers = new Map(); // channel id -> MessageReader
const bySub = new Map(); // subscription id -> channel
const received = new Map(); // topic -> decoded messages (in order)
const followed = new Set(); // topics of "subscribe" steps with "follow"
const subOf = new Map(); // topic -> the subscription id its kept messages come from
const counts = new Map(); // topic -> messages received
const waiters = [];
let serverInfo;
let lastTime;
let graph;
const statuses = [];
const params = [];
const responses = new Map(); // callId -> {response | failure}

function wake() {
  for (const w of [...waiters]) {
    if (w.pred()) {
      waiters.splice(waiters.indexOf(w), 1);
      clearTimeout(w.timer);
      w.resolve();
    }
  }
}
function until(pred, seconds, what) {
  if (pred()) return Promise.resolve();
  return new Promise((resolve) => {
    const timer = setTimeout(() => {
      out({ event: "timeout", what });
      process.exit(3);
    }, seconds * 1000);
    waiters.push({ pred, resolve, timer });
  });
}

client.on("error", (e) => out({ event: "error", message: String(e?.message ?? e) }));
client.on("close", (e) => {
  // what had arrived by then: tells a bridge that closed early from one that sent little
  out({ event: "close", code: e?.code, reason: String(e?.reason ?? ""), received: Object.fromEntries(counts) });
  if (!plan.allowClose) process.exit(4);
});
ws.on("unexpected-response", (_req, res) => {
  out({ event: "refused", status: res.statusCode });
  process.exit(5);
});
client.on("serverInfo", (info) => {
  serverInfo = info;
  out({ event: "serverInfo", name: info.name, capabilities: info.capabilities,
        supportedEncodings: info.supportedEncodings ?? [] });
  wake();
});
client.on("status", (s) => {
  statuses.push(s);
  out({ event: "status", level: s.level, message: s.message });
  wake();
});
function subscribeTo(ch) {
  readers.set(ch.id, new MessageReader(parse(ch.schema, { ros2: true })));
  const id = client.subscribe(ch.id);
  bySub.set(id, ch);
  subOf.set(ch.topic, id);
}
// a followed topic whose channel went or was advertised anew: subscribe to its newest channel
function refollow(topic) {
  const ch = channelOf(topic);
  const keep = received.get(topic);
  if (!followed.has(topic) || !ch || bySub.get(subOf.get(topic))?.id === ch.id || keep.list.length >= keep.limit) return;
  out({ event: "resubscribed", topic, dropped: keep.list.length });
  keep.list = [];
  keep.logTimes = [];
  subscribeTo(ch);
}
client.on("advertise", (list) => {
  for (const ch of list) channels.set(ch.id, ch);
  for (const ch of list) refollow(ch.topic);
  wake();
});
client.on("unadvertise", (ids) => {
  const topics = ids.map((id) => channels.get(id)?.topic).filter((t) => t !== undefined);
  for (const id of ids) channels.delete(id);
  for (const topic of topics) refollow(topic);
  wake();
});
client.on("advertiseServices", (list) => {
  for (const s of list) services.set(s.name, s);
  wake();
});
client.on("unadvertiseServices", (ids) => {
  for (const [name, s] of services) if (ids.includes(s.id)) services.delete(name);
  wake();
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const ch = bySub.get(subscriptionId);
  if (!ch) return;
  counts.set(ch.topic, (counts.get(ch.topic) ?? 0) + 1);
  const keep = received.get(ch.topic);
  if (keep && keep.limit > keep.list.length && subOf.get(ch.topic) === subscriptionId) {
    keep.list.push(readers.get(ch.id).readMessage(data));
    keep.logTimes.push(timestamp); // the server's log time of the message [ns]
  }
  wake();
});
client.on("time", (t) => {
  lastTime = t.timestamp;
  wake();
});
client.on("parameterValues", (p) => {
  params.push(p);
  wake();
});
client.on("connectionGraphUpdate", (g) => {
  graph = g;
  wake();
});
client.on("serviceCallResponse", (r) => {
  responses.set(r.callId, { response: r });
  wake();
});
client.on("serviceCallFailure", (f) => {
  responses.set(f.callId, { failure: f });
  wake();
});

// the newest channel of a topic (the server may advertise a topic's new channel before it
// unadvertises the old one)
const channelOf = (topic) => [...channels.values()].findLast((c) => c.topic === topic);
let callId = 1;

async function call(step, payload) {
  await until(() => services.has(step.service), step.timeout_s ?? 60, `service ${step.service}`);
  const srv = services.get(step.service);
  const id = callId++;
  client.sendServiceCallRequest({ serviceId: step.service_id ?? srv.id, callId: id, encoding: "cdr",
                                   data: payload(srv) });
  await until(() => responses.has(id), step.timeout_s ?? 60, `answer of ${step.service}`);
  const r = responses.get(id);
  if (r.failure) {
    out({ event: "serviceCallFailure", service: step.service, message: r.failure.message });
    return;
  }
  const def = srv.response?.schema ?? srv.responseSchema;
  const reader = new MessageReader(parse(def, { ros2: true }));
  out({ event: "serviceCallResponse", service: step.service, response: reader.readMessage(r.response.data) });
}

async function run() {
  await until(() => serverInfo !== undefined, plan.timeout_s ?? 60, "serverInfo");
  for (const step of plan.steps ?? []) await runStep(step);
  out({ event: "done" });
  plan.allowClose = true;
  client.close();
  process.exit(0);
}

async function runStep(step) {
    const t = step.timeout_s ?? 60;
    switch (step.op) {
      case "channels":
        await until(() => step.topics.every((topic) => channelOf(topic)), t, `channels ${step.topics}`);
        out({ event: "channels", channels: [...channels.values()].map((c) => ({
          topic: c.topic, encoding: c.encoding, schemaName: c.schemaName, schemaEncoding: c.schemaEncoding })) });
        break;
      case "subscribe": {
        const ch = channelOf(step.topic);
        if (!ch) { out({ event: "error", message: `no channel ${step.topic}` }); process.exit(3); }
        received.set(ch.topic, { limit: step.keep ?? 0, list: [], logTimes: [] });
        if (step.follow) followed.add(ch.topic);
        subscribeTo(ch);
        break;
      }
      case "unsubscribe": { // every subscription of the topic
        for (const [subId, ch] of [...bySub]) {
          if (ch.topic === step.topic) { client.unsubscribe(subId); bySub.delete(subId); }
        }
        out({ event: "unsubscribed", topic: step.topic });
        break;
      }
      case "stdin": { // steps as JSON lines on stdin, run as they come, until {"op": "end"} or EOF
        const lines = createInterface({ input: process.stdin })[Symbol.asyncIterator]();
        for (let line = await lines.next(); !line.done; line = await lines.next()) {
          const next = JSON.parse(line.value);
          if (next.op === "end") break;
          await runStep(next);
          out({ event: "ran", op: next.op });
        }
        break;
      }
      case "messages": { // the first `keep` of the topic (its subscribe step's), or the first `n`
        const keep = received.get(step.topic);
        const n = Math.min(step.n ?? keep.limit, keep.limit);
        await until(() => keep.list.length >= n, t, `messages ${step.topic}`);
        out({ event: "messages", topic: step.topic, messages: keep.list, logTimes: keep.logTimes });
        break;
      }
      case "count": { // messages per topic over `seconds` of wall time
        const before = new Map(counts);
        const t0 = Date.now();
        await new Promise((r) => setTimeout(r, step.seconds * 1000));
        const dt = (Date.now() - t0) / 1000;
        const rows = {};
        for (const [topic, n] of counts) rows[topic] = (n - (before.get(topic) ?? 0));
        out({ event: "count", seconds: dt, messages: rows });
        break;
      }
      case "wait_more": { // until every subscribed topic got `n` more messages
        const base = new Map(counts);
        await until(() => [...bySub.values()].every((c) => (counts.get(c.topic) ?? 0) >= (base.get(c.topic) ?? 0) + step.n),
                    t, "more messages");
        out({ event: "alive", counts: Object.fromEntries(counts) });
        break;
      }
      case "subscribe_unknown": {
        const n = statuses.length;
        client.subscribe(step.channel_id);
        await until(() => statuses.length > n, t, "status after a bad subscribe");
        break;
      }
      case "call":
        await call(step, (srv) => {
          const def = srv.request?.schema ?? srv.requestSchema;
          return new MessageWriter(parse(def, { ros2: true })).writeMessage(step.request ?? {});
        });
        break;
      case "call_raw":
        await call(step, () => Uint8Array.from(Buffer.from(step.payload_hex, "hex")));
        break;
      case "get_parameters": {
        const n = params.length;
        client.getParameters(step.names, step.id ?? "get");
        await until(() => params.length > n, t, "parameterValues");
        out({ event: "parameterValues", id: params.at(-1).id, parameters: params.at(-1).parameters });
        break;
      }
      case "set_parameters": {
        const n = params.length;
        client.setParameters(step.parameters, step.id ?? "set");
        await until(() => params.slice(n).some((p) => p.id === (step.id ?? "set")), t, "parameterValues after set");
        const reply = params.slice(n).find((p) => p.id === (step.id ?? "set"));
        out({ event: "parameterValues", id: reply.id, parameters: reply.parameters });
        break;
      }
      case "graph":
        client.subscribeConnectionGraph();
        await until(() => graph !== undefined && (step.topic === undefined ||
          (graph.publishedTopics ?? []).some((p) => p.name === step.topic)), t, "connection graph");
        out({ event: "graph", publishedTopics: graph.publishedTopics, subscribedTopics: graph.subscribedTopics,
              advertisedServices: graph.advertisedServices });
        break;
      case "time": {
        const first = lastTime;
        await until(() => lastTime !== undefined && lastTime !== first, t, "time");
        out({ event: "time", timestamp: lastTime });
        break;
      }
      case "sleep":
        await new Promise((r) => setTimeout(r, step.seconds * 1000));
        break;
      default:
        out({ event: "error", message: `unknown step ${step.op}` });
        process.exit(2);
    }
}

ws.on("open", () => run().catch((e) => { out({ event: "error", message: String(e?.stack ?? e) }); process.exit(1); }));
