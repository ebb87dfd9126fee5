// Every field the JS objects carry is typed in js/index.d.ts, and every typed field is there: a
// frame from analyze() and Stream.process(), Stream.stats(), against the interfaces Frame (less its
// in-page fields) and EngineStats, read from the .d.ts itself. Run by tests/js/test_types.sh.
//   node fields.mjs REPO_DIR
import fs from "node:fs";
import path from "node:path";

const repo = process.argv[2];
const dts = fs.readFileSync(path.join(repo, "js", "index.d.ts"), "utf8");
const fieldsOf = (name) => {
  const m = dts.match(new RegExp(`export interface ${name} (?:extends [\\w.]+ )?\\{([\\s\\S]*?)\\n\\}`));
  if (!m) throw new Error(`index.d.ts has no interface ${name}`);
  const body = m[1].replace(/\/\*\*[\s\S]*?\*\//g, "").replace(/\/\/.*$/gm, "");
  return [...body.matchAll(/^\s+(\w+)(\??):/gm)].map((x) => ({ name: x[1], optional: x[2] === "?" }));
};
const { Speechface } = await import(path.join(repo, "js", "src", "index.js"));
const { Stream } = await import(path.join(repo, "js", "src", "core.js"));
const sf = await Speechface.create();
const x = new Float32Array(48000);
for (let i = 0; i < x.length; i++) x[i] = 0.3 * Math.sin((2 * Math.PI * 180 * i) / 48000);
const frame = sf.analyze(x, 48000)[10];
const s = new Stream(sf.model, 48000);
let viaProcess = null;
s.process(x, (f) => { viaProcess = viaProcess || f; });
const stats = s.stats();
s.destroy();
let failures = 0;
const compare = (what, obj, iface, inPageOnly = []) => {
  const typed = fieldsOf(iface);
  const have = Object.keys(obj);
  for (const k of have) if (!typed.some((t) => t.name === k)) { failures++; console.error(`FAIL ${what}: field ${k} is not in index.d.ts's ${iface}`); }
  for (const t of typed)
    if (!have.includes(t.name) && !(t.optional && inPageOnly.includes(t.name))) { failures++; console.error(`FAIL ${what}: index.d.ts's ${iface}.${t.name} is not on the object`); }
  console.log(`${what}: ${have.length} fields, ${typed.length} typed`);
};
compare("analyze() frame", frame, "Frame", ["contextTime", "emitContextTime", "type"]);
compare("Stream.process() frame", viaProcess, "Frame", ["contextTime", "emitContextTime", "type"]);
compare("Stream.stats()", stats, "EngineStats");
if (failures) process.exit(1);
console.log("fields: every field typed, every typed field there");
