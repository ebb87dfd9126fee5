// Rhubarb Lip Sync (rhubarb-lip-sync-wasm, pinned in package-lock.json) on raw 16-bit 16 kHz mono PCM:
// prints its mouth cues as JSON ([{start, end, value}]) on stdout; its debug lines go to stderr.
//   node rhubarb.mjs audio.s16
import fs from "node:fs";
const log = console.log;
console.log = (...a) => console.error(...a);  // the module's [DEBUG] lines
const { Rhubarb } = await import("rhubarb-lip-sync-wasm");
const result = await Rhubarb.getLipSync(fs.readFileSync(process.argv[2]));
log(JSON.stringify(result.mouthCues));
