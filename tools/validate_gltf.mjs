// Validate glTF/GLB files with the Khronos glTF-Validator: prints one line per file, exits 1 on any error.
// Needs node and `npm install gltf-validator` (run from a folder where it is installed, or set NODE_PATH).
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
const require = createRequire(process.cwd() + "/");
const validator = require("gltf-validator");

let failed = false;
for (const path of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(path)), {
    externalResourceFunction: () => Promise.reject(new Error("external resources are not used")),
  });
  const { numErrors, numWarnings, numInfos } = report.issues;
  console.log(`${path}: ${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos`);
  for (const message of report.issues.messages.filter((m) => m.severity <= 1)) {
    console.log(`  ${message.severity === 0 ? "error" : "warning"} ${message.code}: ${message.message} (${message.pointer ?? ""})`);
  }
  failed ||= numErrors > 0;
}
process.exit(failed ? 1 : 0);
