// An independent reader of rosbag2 bags, with the libraries Foxglove reads them with: @mcap/core (indexed
// MCAP reading, as Foxglove and rosbag2 need it), @mcap/support (chunk decompression), @foxglove/rosmsg (the
// ros2msg schemas) and @foxglove/rosmsg2-serialization (CDR).  Nothing of the suite's Python code is used.
//
//   node read_bag.mjs BAG_FOLDER [--all-messages TOPIC ...]
//
// Prints one JSON object: the metadata fields rosbag2 Jazzy requires that are missing, and for each file and
// topic the schema and message encodings, the channel metadata, the message count, whether log times never
// decrease, the most bytes a message had past its decoded end (CDR alignment padding, under 8), the first and last decoded message (and every decoded message of the topics named after
// --all-messages).  Exit status 1, with the reason on stderr, when the bag cannot be read or a message cannot
// be decoded.
import { open } from "node:fs/promises";
import { readFileSync } from "node:fs";
import path from "node:path";

import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import { parse as parseMessageDefinition } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import * as zstd from "@foxglove/wasm-zstd";
import YAML from "yaml";

// Fields that rosbag2 Jazzy (metadata version 9) reads from metadata.yaml.
const REQUIRED_ROOT = [
  "version", "storage_identifier", "duration", "starting_time", "message_count", "topics_with_message_count",
  "compression_format", "compression_mode", "relative_file_paths", "files", "custom_data", "ros_distro",
];
const REQUIRED_TOPIC = ["name", "type", "serialization_format", "offered_qos_profiles", "type_description_hash"];
const REQUIRED_QOS = [
  "history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
  "liveliness_lease_duration", "avoid_ros_namespace_conventions",
];
const REQUIRED_FILE = ["path", "starting_time", "duration", "message_count"];

function fail(message) {
  process.stderr.write(`read_bag: ${message}\n`);
  process.exit(1);
}

function missingFields(root) {
  const missing = REQUIRED_ROOT.filter((k) => !(k in root)).map((k) => k);
  (root.topics_with_message_count ?? []).forEach((t, i) => {
    if (!("message_count" in t)) missing.push(`topics_with_message_count[${i}].message_count`);
    const meta = t.topic_metadata ?? {};
    REQUIRED_TOPIC.filter((k) => !(k in meta)).forEach((k) => missing.push(`topics[${i}].${k}`));
    const qos = meta.offered_qos_profiles;
    if (root.version >= 9 && !Array.isArray(qos)) missing.push(`topics[${i}].offered_qos_profiles (a sequence)`);
    (Array.isArray(qos) ? qos : []).forEach((q, j) => {
      REQUIRED_QOS.filter((k) => !(k in q)).forEach((k) => missing.push(`topics[${i}].qos[${j}].${k}`));
    });
  });
  (root.files ?? []).forEach((f, i) => {
    REQUIRED_FILE.filter((k) => !(k in f)).forEach((k) => missing.push(`files[${i}].${k}`));
  });
  return missing;
}

// The content size a zstd frame header declares (rosbag2 "file" compression); null if it declares none.
function zstdContentSize(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (view.getUint32(0, true) !== 0xfd2fb528) throw new Error("not a zstd frame");
  const descriptor = bytes[4];
  const sizeFlag = descriptor >> 6;
  const singleSegment = (descriptor >> 5) & 1;
  const dictionaryBytes = [0, 1, 2, 4][descriptor & 3];
  let offset = 5 + (singleSegment ? 0 : 1) + dictionaryBytes;
  const sizeBytes = [singleSegment ? 1 : 0, 2, 4, 8][sizeFlag];
  if (sizeBytes === 0) return null;
  if (sizeBytes === 1) return bytes[offset];
  if (sizeBytes === 2) return view.getUint16(offset, true) + 256;
  if (sizeBytes === 4) return view.getUint32(offset, true);
  return Number(view.getBigUint64(offset, true));
}

function unzstd(bytes) {
  const size = zstdContentSize(bytes);
  if (size === null) throw new Error("the zstd frame does not declare its size");
  return zstd.decompress(bytes, size);
}

// Decoded messages as JSON: big integers as numbers, typed arrays as arrays.
function plain(value) {
  if (typeof value === "bigint") return Number(value);
  if (ArrayBuffer.isView(value)) return Array.from(value, plain);
  if (Array.isArray(value)) return value.map(plain);
  if (value && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}

async function readFile(file, compressionMode, handlers, wanted, topics) {
  let readable;
  let handle;
  if (compressionMode === "file") {
    const bytes = unzstd(readFileSync(file));
    readable = {
      size: async () => BigInt(bytes.byteLength),
      read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
    };
  } else {
    handle = await open(file, "r");
    readable = new FileHandleReadable(handle);
  }
  try {
    const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers: handlers });
    if (reader.header.profile !== "ros2") throw new Error(`${file}: profile ${reader.header.profile}, not ros2`);
    const decoders = new Map();
    for (const [id, channel] of reader.channelsById) {
      const schema = reader.schemasById.get(channel.schemaId);
      if (!schema) throw new Error(`${file}: channel ${channel.topic} has no schema`);
      const text = new TextDecoder().decode(schema.data);
      decoders.set(id, new MessageReader(parseMessageDefinition(text, { ros2: true })));
      const entry = topics[channel.topic] ?? (topics[channel.topic] = {
        type: schema.name, schema_encoding: schema.encoding, message_encoding: channel.messageEncoding,
        metadata: Object.fromEntries(channel.metadata), count: 0, ordered: true, trailing_bytes: 0,
        first: null, last: null, first_log_time_ns: null, last_log_time_ns: null, messages: undefined,
      });
      if (entry.type !== schema.name) throw new Error(`${channel.topic} changes type to ${schema.name} in ${file}`);
    }
    const summary = { path: path.basename(file), chunks: reader.chunkIndexes.length,
      compressions: [...new Set(reader.chunkIndexes.map((c) => c.compression))].sort(),
      message_count: Number(reader.statistics?.messageCount ?? -1), read: 0, ordered: true };
    let last = -1n;
    for await (const message of reader.readMessages({ validateCrcs: true })) {
      const channel = reader.channelsById.get(message.channelId);
      const entry = topics[channel.topic];
      const data = compressionMode === "message" ? unzstd(message.data) : message.data;
      const decoder = decoders.get(message.channelId);
      let decoded;
      try {
        decoded = plain(decoder.readMessage(data));
      } catch (error) {
        throw new Error(`${channel.topic}: message ${entry.count} does not decode: ${error.message}`);
      }
      entry.trailing_bytes = Math.max(entry.trailing_bytes, data.byteLength - decoder.lastReadByteLength());
      if (message.logTime < last) summary.ordered = false;
      last = message.logTime;
      const stamp = Number(message.logTime);
      if (entry.last_log_time_ns !== null && stamp < entry.last_log_time_ns) entry.ordered = false;
      if (entry.first === null) { entry.first = decoded; entry.first_log_time_ns = stamp; }
      entry.last = decoded;
      entry.last_log_time_ns = stamp;
      entry.count += 1;
      if (wanted.has(channel.topic)) (entry.messages ??= []).push(decoded);
      summary.read += 1;
    }
    return summary;
  } finally {
    if (handle) await handle.close();
  }
}

async function main() {
  const [bag, ...rest] = process.argv.slice(2);
  if (!bag) fail("usage: node read_bag.mjs BAG_FOLDER [--all-messages TOPIC ...]");
  const wanted = new Set(rest[0] === "--all-messages" ? rest.slice(1) : []);
  let root;
  try {
    root = YAML.parse(readFileSync(path.join(bag, "metadata.yaml"), "utf8")).rosbag2_bagfile_information;
  } catch (error) {
    fail(`${bag}/metadata.yaml: ${error.message}`);
  }
  if (!root) fail(`${bag}/metadata.yaml has no rosbag2_bagfile_information`);
  if (root.storage_identifier !== "mcap") fail(`storage ${root.storage_identifier} is not mcap`);
  await zstd.isLoaded;
  const handlers = await loadDecompressHandlers();
  const mode = String(root.compression_mode ?? "").toLowerCase();
  const topics = {};
  const files = [];
  try {
    for (const name of root.relative_file_paths) {
      files.push(await readFile(path.join(bag, name), mode, handlers, wanted, topics));
    }
  } catch (error) {
    fail(error.message);
  }
  process.stdout.write(JSON.stringify({
    version: root.version, missing_fields: missingFields(root), compression_mode: mode, files, topics,
  }) + "\n");
}

await main();
