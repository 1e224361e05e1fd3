// Check an MCAP file with the official TypeScript library, as Foxglove-style viewers read it, and print
// what it holds as JSON (read_log.mjs decodes a log's messages; this script only checks a file's integrity). Two independent passes: the indexed reader (summary, footer, chunk
// indexes; every message and attachment with its CRC checked) and the stream reader over the
// whole file (chunk CRCs and the data-section CRC checked). Exit code 1 and the reason on stderr
// when either pass refuses the file.
//
// Usage: node check_mcap.mjs FILE.mcap
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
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
    const readable = {
      size: async () => BigInt((await handle.stat()).size),
      read: async (offset, length) => {
        const buffer = new Uint8Array(Number(length));
        await handle.read(buffer, 0, Number(length), Number(offset));
        return buffer;
      },
    };
    const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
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
