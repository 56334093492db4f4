#!/usr/bin/env node
// check-mcap.mjs FILE...
//
// Opens each MCAP file the way Foxglove Studio does (@mcap/core McapIndexedReader over a
// random-access readable, zstd/lz4-less), reads every message with readMessages(), counts per
// topic and compares with the summary's Statistics record (messageCount, channelMessageCounts).
// Also applies Foxglove 1.48's own stricter rule: its bundled @mcap/core throws
// "Chunks without message indexes are not currently supported" for any chunk index whose
// messageIndexLength is 0, whereas @mcap/core 2.2.2 only throws for such chunks when they
// have non-zero start/end times.
//
// It also applies Foxglove 1.48's JSON-schema rules (foxglove-jsonschema.mjs) to every json
// channel and lists the problems Foxglove would show as "schemaProblems"; these fail the file
// only with --strict-schemas.
//
// Prints one JSON line per file; exits 1 if any file fails.

import { open } from "node:fs/promises";
import { pathToFileURL } from "node:url";
import { McapIndexedReader } from "@mcap/core";
import { decompress as zstdDecompress } from "fzstd";
import { checkChannelSchema } from "./foxglove-jsonschema.mjs";

export const decompressHandlers = {
  zstd: (buffer, decompressedSize) => {
    const out = zstdDecompress(buffer, new Uint8Array(Number(decompressedSize)));
    if (out.byteLength !== Number(decompressedSize)) {
      throw new Error(`zstd: decompressed ${out.byteLength} bytes, chunk says ${decompressedSize}`);
    }
    return out;
  },
};

export class FileReadable {
  constructor(handle, size) {
    this.handle = handle;
    this._size = size;
  }
  static async open(path) {
    const handle = await open(path, "r");
    const { size } = await handle.stat();
    return new FileReadable(handle, size);
  }
  async size() {
    return BigInt(this._size);
  }
  async read(offset, length) {
    const n = Number(length);
    const buf = new Uint8Array(n);
    let done = 0;
    while (done < n) {
      const { bytesRead } = await this.handle.read(buf, done, n - done, Number(offset) + done);
      if (bytesRead === 0) throw new Error(`short read at ${offset}+${done} (file size ${this._size})`);
      done += bytesRead;
    }
    return buf;
  }
  async close() {
    await this.handle.close();
  }
}

/** Opens an MCAP file with McapIndexedReader. Caller must close the returned readable. */
export async function openIndexed(path) {
  const readable = await FileReadable.open(path);
  try {
    const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    return { reader, readable };
  } catch (err) {
    await readable.close();
    throw err;
  }
}

export async function checkFile(path, { strictSchemas = false } = {}) {
  const result = { file: path, ok: false };
  let readable;
  try {
    const opened = await openIndexed(path);
    readable = opened.readable;
    const reader = opened.reader;
    const stats = reader.statistics;
    if (!stats) throw new Error("summary has no Statistics record");
    if (reader.chunkIndexes.length === 0) throw new Error("summary has no chunk indexes");
    const noIndex = reader.chunkIndexes.filter((c) => c.messageIndexLength === 0n);
    if (noIndex.length > 0) {
      throw new Error(
        `Chunks without message indexes are not currently supported ` +
          `(${noIndex.length} of ${reader.chunkIndexes.length} chunk indexes have messageIndexLength 0; ` +
          `first at offset ${noIndex[0].chunkStartOffset})`,
      );
    }
    const schemaProblems = [];
    for (const channel of [...reader.channelsById.values()].sort((a, b) => a.id - b.id)) {
      const problem = checkChannelSchema(channel, reader.schemasById.get(channel.schemaId));
      if (problem) schemaProblems.push(problem);
    }
    result.schemaProblems = schemaProblems;
    const perChannel = new Map();
    const topics = {};
    let total = 0;
    let lastLogTime = -1n;
    for await (const msg of reader.readMessages()) {
      if (msg.logTime < lastLogTime) {
        throw new Error(`readMessages() went back in time: ${msg.logTime} after ${lastLogTime}`);
      }
      lastLogTime = msg.logTime;
      total++;
      perChannel.set(msg.channelId, (perChannel.get(msg.channelId) ?? 0) + 1);
      const channel = reader.channelsById.get(msg.channelId);
      if (!channel) throw new Error(`message on unknown channel id ${msg.channelId}`);
      topics[channel.topic] = (topics[channel.topic] ?? 0) + 1;
    }
    result.messages = total;
    result.topics = Object.fromEntries(Object.entries(topics).sort(([a], [b]) => a.localeCompare(b)));
    const errors = [];
    if (BigInt(total) !== stats.messageCount) {
      errors.push(`read ${total} messages, statistics.messageCount says ${stats.messageCount}`);
    }
    const ids = new Set([...perChannel.keys(), ...stats.channelMessageCounts.keys()]);
    for (const id of [...ids].sort((a, b) => a - b)) {
      const got = BigInt(perChannel.get(id) ?? 0);
      const want = stats.channelMessageCounts.get(id) ?? 0n;
      if (got !== want) {
        const topic = reader.channelsById.get(id)?.topic ?? "?";
        errors.push(`channel ${id} (${topic}): read ${got} messages, channelMessageCounts says ${want}`);
      }
    }
    if (reader.channelsById.size !== stats.channelCount) {
      errors.push(`${reader.channelsById.size} channels in summary, statistics.channelCount says ${stats.channelCount}`);
    }
    if (total > 0 && (stats.messageEndTime !== lastLogTime)) {
      errors.push(`last message logTime ${lastLogTime}, statistics.messageEndTime says ${stats.messageEndTime}`);
    }
    if (strictSchemas && schemaProblems.length > 0) errors.push(...schemaProblems);
    if (errors.length > 0) throw new Error(errors.join("; "));
    result.ok = true;
  } catch (err) {
    result.ok = false;
    result.error = err instanceof Error ? err.message : String(err);
  } finally {
    await readable?.close();
  }
  return result;
}

async function main() {
  const args = process.argv.slice(2);
  const strictSchemas = args.includes("--strict-schemas");
  const files = args.filter((a) => a !== "--strict-schemas");
  if (files.length === 0) {
    process.stderr.write("usage: node check-mcap.mjs [--strict-schemas] FILE.mcap...\n");
    process.exit(2);
  }
  let failed = false;
  for (const f of files) {
    const r = await checkFile(f, { strictSchemas });
    // ok/error first, the (long) topics map last
    const { file, ok, error, messages, schemaProblems, topics } = r;
    process.stdout.write(JSON.stringify({ file, ok, ...(error ? { error } : {}), messages, schemaProblems, topics }) + "\n");
    if (!r.ok) failed = true;
  }
  process.exit(failed ? 1 : 0);
}

if (process.argv[1] && import.meta.url === pathToFileURL(process.argv[1]).href) {
  await main();
}
