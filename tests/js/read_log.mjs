// Reads a railcosim MCAP log with the TypeScript MCAP reader and prints a JSON summary on stdout.
// Independent of railcosim's Python code: @mcap/core reads and checks the records (CRCs of chunks and
// of the data section), @mcap/support decompresses chunks and builds protobuf types from the schemas
// stored in the file, and @foxglove/schemas gives the fields of every well-known foxglove.* type.
// Usage: node read_log.mjs LOG.mcap  ->  {"topics": {topic: {schema, encoding, count, fields, first,
// last, sums, schema_differences}}, "metadata": {...}, "attachments": [...]}
import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers, protobufFromBinaryDescriptor } from "@mcap/support";
import * as foxgloveSchemas from "@foxglove/schemas/jsonschema.js";
import { open } from "node:fs/promises";

const path = process.argv[2];
const handle = await open(path, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, length) => {
    const buffer = new Uint8Array(Number(length));
    await handle.read(buffer, 0, Number(length), Number(offset));
    return buffer;
  },
};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers: await loadDecompressHandlers() });

const wellKnown = {};
for (const schema of Object.values(foxgloveSchemas.default ?? foxgloveSchemas)) {
  if (schema && schema.title) wellKnown[schema.title] = schema;
}

// fields in which a decoded well-known message and its @foxglove/schemas definition differ, recursively:
// "+path" a field the definition lacks, "-path" a field of the definition the message lacks. The JSON
// definitions write times as {sec, nsec}, protobuf as google.protobuf.Timestamp/Duration {seconds, nanos}.
function schemaDifferences(value, schema, where) {
  if (!schema || value === null || typeof value !== "object") return [];
  if (Array.isArray(value)) return value.flatMap((v, k) => schemaDifferences(v, schema.items, `${where}[${k}]`));
  let props = schema.properties ?? {};
  if ("sec" in props && "nsec" in props) props = { seconds: props.sec, nanos: props.nsec };
  const extra = Object.keys(value).flatMap((key) =>
    key in props ? schemaDifferences(value[key], props[key], `${where}.${key}`) : [`+${where}.${key}`]);
  return extra.concat(Object.keys(props).filter((key) => !(key in value)).map((key) => `-${where}.${key}`));
}

const types = new Map();
function decoder(schema) {
  if (!types.has(schema.id)) {
    if (schema.encoding === "protobuf") {
      const type = protobufFromBinaryDescriptor(schema.data).lookupType(schema.name);
      types.set(schema.id, (data) => type.toObject(type.decode(data), { longs: Number, defaults: true, arrays: true }));
    } else if (schema.encoding === "jsonschema") {
      const text = new TextDecoder();
      types.set(schema.id, (data) => JSON.parse(text.decode(data)));
    } else {
      throw new Error(`unexpected schema encoding ${schema.encoding} of ${schema.name}`);
    }
  }
  return types.get(schema.id);
}

const topics = {};
for await (const message of reader.readMessages({ validateCrcs: true })) {
  const channel = reader.channelsById.get(message.channelId);
  const schema = reader.schemasById.get(channel.schemaId);
  const value = decoder(schema)(message.data);
  if (message.publishTime !== message.logTime) throw new Error(`${channel.topic}: publish_time != log_time`);
  const entry = (topics[channel.topic] ??= {
    schema: schema.name, encoding: channel.messageEncoding, count: 0, fields: Object.keys(value),
    first: value, first_log_time: Number(message.logTime), sums: {}, schema_differences: [],
  });
  entry.count += 1;
  entry.last = value;
  entry.last_log_time = Number(message.logTime);
  for (const [key, v] of Object.entries(value)) {
    if (typeof v === "number" || typeof v === "boolean") entry.sums[key] = (entry.sums[key] ?? 0) + Number(v);
  }
  if (schema.name.startsWith("foxglove.")) {
    if (!(schema.name in wellKnown)) throw new Error(`${schema.name} is not a foxglove well-known type`);
    entry.schema_differences.push(...schemaDifferences(value, wellKnown[schema.name], ""));
  }
}
const metadata = {};
for await (const record of reader.readMetadata()) metadata[record.name] = Object.fromEntries(record.metadata);
const attachments = [];
for await (const attachment of reader.readAttachments()) attachments.push(attachment.name);
await handle.close();
process.stdout.write(JSON.stringify({ topics, metadata, attachments }, (k, v) => (typeof v === "bigint" ? Number(v) : v)));
