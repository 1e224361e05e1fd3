// Read an MCAP file with the official TypeScript library, as Foxglove-style viewers do, and print
// what it holds as JSON. Two independent passes: the indexed reader (summary, footer, chunk
// indexes; every message and attachment with its CRC checked) and the stream reader over the
// whole file (chunk CRCs and the data-section CRC checked). Exit code 1 and the reason on stderr
// when either pass refuses the file.
//
// Usage: node check_mcap.mjs FILE.mcap
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import { open, readFile } from "node:fs/promises";

const path = process.argv[2];
if (!path) {
  console.error("usage: node check_mcap.mjs FILE.mcap");
  process.exit(2);
}

async function indexedPass(decompressHandlers) {
  const handle = await open(path, "r");
  try {
    const reader = await McapIndexedReader.Initialize({
      readable: new FileHandleReadable(handle),
      decompressHandlers,
    });
    const topics = {};
    let messages = 0;
    for await (const message of reader.readMessages({ validateCrcs: true })) {
      const topic = reader.channelsById.get(message.channelId)?.topic ?? `<channel ${message.channelId}>`;
      topics[topic] = (topics[topic] ?? 0) + 1;
      messages += 1;
    }
    const metadata = [];
    for await (const record of reader.readMetadata()) metadata.push(record.name);
    const attachments = [];
    for await (const record of reader.readAttachments({ validateCrcs: true })) attachments.push(record.name);
    return {
      messages,
      topics,
      metadata,
      attachments,
      statisticsMessageCount: reader.statistics ? Number(reader.statistics.messageCount) : null,
      chunks: reader.chunkIndexes.length,
    };
  } finally {
    await handle.close();
  }
}

async function streamPass(decompressHandlers) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(await readFile(path));
  let messages = 0;
  let footer = false;
  for (let record; (record = reader.nextRecord()); ) {
    if (record.type === "Message") messages += 1;
    if (record.type === "Footer") footer = true;
  }
  if (!reader.done()) throw new Error("the stream reader did not reach the end of the file");
  return { messages, footer };
}

try {
  const decompressHandlers = await loadDecompressHandlers();
  const indexed = await indexedPass(decompressHandlers);
  const stream = await streamPass(decompressHandlers);
  console.log(JSON.stringify({ file: path, reader: "@mcap/core", indexed, stream }));
} catch (error) {
  console.error(`${path}: refused by @mcap/core: ${error instanceof Error ? error.message : String(error)}`);
  process.exit(1);
}
