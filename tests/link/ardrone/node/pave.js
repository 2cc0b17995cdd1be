// Splits a PaVE stream with the npm ar-drone PaVEParser and prints each frame as JSON.
// argv: the stream file, then the chunk size in bytes for the writes (the parser buffers
// across writes). stdout: a JSON array of headers, the payload as its length and SHA-256.
'use strict';
const crypto = require('crypto');
const fs = require('fs');
const PaVEParser = require('ar-drone/lib/video/PaVEParser');

const stream = fs.readFileSync(process.argv[2]);
const chunkBytes = Number(process.argv[3] || stream.length);
const parser = new PaVEParser();
const frames = [];
parser.on('data', (frame) => {
  const header = {};
  for (const [key, value] of Object.entries(frame)) {
    if (!Buffer.isBuffer(value) && value !== null) header[key] = value;
  }
  header.payload_length = frame.payload.length;
  header.payload_sha256 = crypto.createHash('sha256').update(frame.payload).digest('hex');
  frames.push(header);
});
parser.on('error', (error) => { frames.push({error: String(error.message)}); });
for (let at = 0; at < stream.length; at += chunkBytes) {
  parser.write(stream.subarray(at, at + chunkBytes));
}
process.stdout.write(JSON.stringify(frames));
