// Read an MCAP with Foxglove's own TypeScript reader (@mcap/core, indexed) and print, as JSON,
// every channel with its schema and message count, plus the metadata record names.
// Usage: node read_mcap.mjs FILE.mcap   (run where node_modules holds @mcap/core)
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import zstd from "@foxglove/wasm-zstd";
import lz4 from "@foxglove/wasm-lz4";

const handle = await open(process.argv[2], "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, size) => {
    const buf = new Uint8Array(Number(size));
    await handle.read(buf, 0, Number(size), Number(offset));
    return buf;
  },
};
await zstd.isLoaded;
await lz4.isLoaded;
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: {
    zstd: (data, size) => zstd.decompress(data, Number(size)),
    lz4: (data, size) => lz4(data, Number(size)),
  },
});
const decoder = new TextDecoder();
const channels = {};
for (const [id, ch] of reader.channelsById) {
  const schema = reader.schemasById.get(ch.schemaId);
  let parsedSchema = null;
  if (schema && schema.encoding === "jsonschema") {
    parsedSchema = JSON.parse(decoder.decode(schema.data));
  }
  channels[id] = {
    topic: ch.topic, messageEncoding: ch.messageEncoding,
    schemaName: schema ? schema.name : null, schemaEncoding: schema ? schema.encoding : null,
    schemaTitle: parsedSchema ? parsedSchema.title : null,
    properties: parsedSchema && parsedSchema.properties ? Object.keys(parsedSchema.properties) : [],
    count: 0, badJson: 0, firstLogTime: null,
  };
}
for await (const msg of reader.readMessages()) {
  const c = channels[msg.channelId];
  c.count += 1;
  if (c.firstLogTime === null) c.firstLogTime = msg.logTime.toString();
  if (c.messageEncoding === "json") {
    try { JSON.parse(decoder.decode(msg.data)); } catch { c.badJson += 1; }
  }
}
const metadata = [];
for await (const m of reader.readMetadata()) metadata.push(m.name);
await handle.close();
console.log(JSON.stringify({ channels: Object.values(channels), metadata }));
