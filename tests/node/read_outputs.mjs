// Reads posefix outputs with the libraries Foxglove is built on, and fails on anything they
// cannot read.
//
//   node tests/node/read_outputs.mjs [--expect TOPIC]... OUT.mcap...
//
// For every file: opens it with McapIndexedReader (@mcap/core; zstd chunks through fzstd),
// reads every message of the channels posefix writes (`/posefix/*` and `/tf`) in log-time
// order (and checks that order), and per message encoding:
// - json: validates against the JSON Schema of its name in @foxglove/schemas (`foxglove.X`),
//   or, for posefix's own `posefix.*` schemas, against the schema text in the file; every JSON
//   message is also validated against the file's own schema;
// - cdr: decodes with the file's ros2msg schema text (@foxglove/rosmsg `parse` with
//   `ros2: true`, @foxglove/rosmsg2-serialization `MessageReader`);
// - protobuf: decodes with the file's FileDescriptorSet (protobufjs `Root.fromDescriptor`)
//   and checks every required field path of the decoded message by `verify`.
// The channels /posefix/pose, /posefix/alignment and /tf must be there (each `--expect TOPIC`
// adds one) and hold at least one message. Exits 1 with a message naming the file, topic and
// message on the first failure of a file (the other files are still read), 2 on bad usage.

import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { decompress as zstdDecompress } from "fzstd";
import { parse as parseRosmsg } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import * as foxgloveJsonSchemas from "@foxglove/schemas/jsonschema.js";
import protobuf from "protobufjs";
import "protobufjs/ext/descriptor.js";
import Ajv from "ajv";

const REQUIRED_TOPICS = ["/posefix/pose", "/posefix/alignment", "/tf"];

function usage(message) {
  console.error(`${message}\nusage: node read_outputs.mjs [--expect TOPIC]... OUT.mcap...`);
  process.exit(2);
}

const files = [];
const expected = [...REQUIRED_TOPICS];
const argv = process.argv.slice(2);
for (let i = 0; i < argv.length; i++) {
  if (argv[i] === "--expect") {
    if (i + 1 >= argv.length) usage("--expect needs a topic");
    expected.push(argv[++i]);
  } else if (argv[i].startsWith("-")) {
    usage(`unknown option ${argv[i]}`);
  } else {
    files.push(argv[i]);
  }
}
if (files.length === 0) usage("no files given");

class Failure extends Error {}

function fail(message) {
  throw new Failure(message);
}

function fileReadable(handle, size) {
  return {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      let done = 0;
      while (done < buf.length) {
        const { bytesRead } = await handle.read(buf, done, buf.length - done, Number(offset) + done);
        if (bytesRead === 0) fail(`short read at offset ${offset}`);
        done += bytesRead;
      }
      return buf;
    },
  };
}

const ajv = new Ajv({ strict: false, allErrors: true });
const validatorCache = new Map();

function validatorFor(key, schema) {
  let v = validatorCache.get(key);
  if (!v) {
    v = ajv.compile(schema);
    validatorCache.set(key, v);
  }
  return v;
}

/** The published JSON Schema of a Foxglove schema name (`foxglove.SceneUpdate`), or undefined. */
function publishedJsonSchema(name) {
  if (!name.startsWith("foxglove.")) return undefined;
  return foxgloveJsonSchemas[name.slice("foxglove.".length)];
}

function describeErrors(errors) {
  return (errors ?? [])
    .slice(0, 5)
    .map((e) => `${e.instancePath || "/"} ${e.message}`)
    .join("; ");
}

/** A decoder for the messages of one channel: bytes -> value, throwing a Failure. */
function makeDecoder(channel, schema) {
  const what = `channel ${channel.id} ${channel.topic} (${channel.messageEncoding}, schema ${schema?.name ?? "none"})`;
  const text = schema ? new TextDecoder().decode(schema.data) : "";
  switch (channel.messageEncoding) {
    case "json": {
      if (!schema || schema.encoding !== "jsonschema") fail(`${what}: json channel without a jsonschema schema`);
      let own;
      try {
        own = JSON.parse(text);
      } catch (e) {
        fail(`${what}: schema data is not JSON: ${e.message}`);
      }
      const validators = [["the file's schema", validatorFor(`file:${schema.name}:${text}`, own)]];
      const published = publishedJsonSchema(schema.name);
      if (schema.name.startsWith("foxglove.")) {
        if (!published) fail(`${what}: @foxglove/schemas has no schema ${schema.name}`);
        validators.push(["@foxglove/schemas", validatorFor(`published:${schema.name}`, published)]);
      } else if (!schema.name.startsWith("posefix.")) {
        fail(`${what}: unexpected schema name ${schema.name}`);
      }
      return (data) => {
        let value;
        try {
          value = JSON.parse(new TextDecoder("utf-8", { fatal: true }).decode(data));
        } catch (e) {
          fail(`${what}: message is not JSON: ${e.message}`);
        }
        for (const [source, validate] of validators) {
          if (!validate(value)) fail(`${what}: invalid against ${source}: ${describeErrors(validate.errors)}`);
        }
        return value;
      };
    }
    case "cdr": {
      if (!schema || schema.encoding !== "ros2msg") fail(`${what}: cdr channel without a ros2msg schema`);
      let reader;
      try {
        reader = new MessageReader(parseRosmsg(text, { ros2: true }));
      } catch (e) {
        fail(`${what}: @foxglove/rosmsg cannot parse the schema: ${e.message}`);
      }
      return (data) => {
        try {
          return reader.readMessage(data);
        } catch (e) {
          fail(`${what}: cannot decode message: ${e.message}`);
        }
      };
    }
    case "protobuf": {
      if (!schema || schema.encoding !== "protobuf") fail(`${what}: protobuf channel without a protobuf schema`);
      let type;
      try {
        const root = protobuf.Root.fromDescriptor(schema.data);
        type = root.lookupType(schema.name);
      } catch (e) {
        fail(`${what}: protobufjs cannot use the FileDescriptorSet: ${e.message}`);
      }
      return (data) => {
        let message;
        try {
          message = type.decode(data);
        } catch (e) {
          fail(`${what}: cannot decode message: ${e.message}`);
        }
        const problem = type.verify(message);
        if (problem) fail(`${what}: decoded message does not verify: ${problem}`);
        return type.toObject(message, { longs: Number, defaults: true });
      };
    }
    default:
      fail(`${what}: unknown message encoding`);
  }
}

/** Checks of a decoded message's content, by schema name. */
function checkContent(schemaName, value, where) {
  const finite = (x, name) => {
    if (typeof x !== "number" || !Number.isFinite(x)) fail(`${where}: ${name} is ${x}, expected a finite number`);
  };
  switch (schemaName) {
    case "visualization_msgs/msg/MarkerArray":
      if (!Array.isArray(value.markers)) fail(`${where}: no markers list`);
      for (const m of value.markers) {
        if (m.header.frame_id === "" && m.action !== 3) fail(`${where}: marker ${m.id} without a frame`);
        finite(m.pose.position.x, "marker x");
        finite(m.pose.position.y, "marker y");
      }
      break;
    case "foxglove.SceneUpdate":
      for (const e of value.entities ?? []) {
        if (!e.id) fail(`${where}: entity without id`);
        for (const c of e.cylinders ?? []) finite(c.pose?.position?.x, "cylinder x");
      }
      break;
    case "geometry_msgs/msg/PoseWithCovarianceStamped":
      finite(value.pose.pose.position.x, "pose x");
      break;
    case "foxglove.PoseInFrame":
      finite(value.pose.position.x, "pose x");
      break;
    default:
      break;
  }
}

async function readFile(path) {
  const handle = await open(path, "r");
  try {
    const { size } = await handle.stat();
    const reader = await McapIndexedReader.Initialize({
      readable: fileReadable(handle, size),
      decompressHandlers: {
        zstd: (buffer, decompressedSize) => {
          const out = zstdDecompress(buffer);
          if (BigInt(out.length) !== decompressedSize) {
            fail(`zstd chunk decompressed to ${out.length} bytes, the chunk says ${decompressedSize}`);
          }
          return out;
        },
      },
    });
    const wanted = [...reader.channelsById.values()].filter(
      (c) => c.topic.startsWith("/posefix/") || c.topic === "/tf",
    );
    const topics = [...new Set(wanted.map((c) => c.topic))];
    for (const t of expected) {
      if (!topics.includes(t)) fail(`no channel ${t} (channels: ${[...new Set([...reader.channelsById.values()].map((c) => c.topic))].join(", ")})`);
    }
    const decoders = new Map();
    for (const c of wanted) {
      const schema = c.schemaId === 0 ? undefined : reader.schemasById.get(c.schemaId);
      if (c.schemaId !== 0 && !schema) fail(`channel ${c.id} ${c.topic}: schema ${c.schemaId} missing`);
      decoders.set(c.id, { decode: makeDecoder(c, schema), schemaName: schema?.name ?? "", topic: c.topic });
    }
    const counts = new Map(topics.map((t) => [t, 0]));
    let lastLogTime = -1n;
    let n = 0;
    for await (const msg of reader.readMessages({ topics, validateCrcs: true })) {
      const d = decoders.get(msg.channelId);
      if (!d) fail(`message on unexpected channel ${msg.channelId}`);
      if (msg.logTime < lastLogTime) fail(`${d.topic}: log time ${msg.logTime} after ${lastLogTime}: not in time order`);
      lastLogTime = msg.logTime;
      const where = `${d.topic} message ${counts.get(d.topic)} (log time ${msg.logTime})`;
      const value = d.decode(msg.data);
      checkContent(d.schemaName, value, where);
      counts.set(d.topic, counts.get(d.topic) + 1);
      n++;
    }
    for (const t of expected) {
      if (counts.get(t) === 0) fail(`channel ${t} has no message`);
    }
    const summary = [...counts].map(([t, k]) => `${t} ${k}`).join(", ");
    console.log(`ok ${path}: ${n} messages read and checked (${summary})`);
  } finally {
    await handle.close();
  }
}

let failed = 0;
for (const path of files) {
  try {
    await readFile(path);
  } catch (e) {
    failed++;
    const message = e instanceof Failure ? e.message : e.stack ?? String(e);
    console.error(`FAIL ${path}: ${message}`);
  }
}
console.log(`${files.length - failed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
