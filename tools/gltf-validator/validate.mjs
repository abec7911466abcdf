// Validates GLB files with the Khronos glTF validator; prints one JSON line per file
// {"file", "errors", "warnings", "infos", "hints", "messages": [first ten errors/warnings]}.
// Exit 1 when any file has errors.
import { readFileSync } from "node:fs";
import validator from "gltf-validator";

let failed = false;
for (const file of process.argv.slice(2)) {
  const bytes = new Uint8Array(readFileSync(file));
  const r = await validator.validateBytes(bytes, { maxIssues: 1000 });
  const i = r.issues;
  const messages = i.messages.filter((m) => m.severity <= 1).slice(0, 10).map((m) => `${m.code} ${m.pointer ?? ""}: ${m.message}`);
  console.log(JSON.stringify({ file, errors: i.numErrors, warnings: i.numWarnings, infos: i.numInfos, hints: i.numHints, messages }));
  if (i.numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
