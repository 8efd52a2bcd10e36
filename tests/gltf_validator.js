// Runs the Khronos glTF-Validator over glTF files and prints one JSON report:
// {"<path>": {"errors": N, "warnings": N, "messages": [{code, message, pointer, severity}]}}.
// Usage: node gltf_validator.js MODULE_DIR FILE...   (MODULE_DIR holds gltf-validator)
"use strict";
const fs = require("fs");
const path = require("path");
const validator = require(path.resolve(process.argv[2]));

async function main() {
  const report = {};
  for (const file of process.argv.slice(3)) {
    const data = new Uint8Array(fs.readFileSync(file));
    const result = await validator.validateBytes(data, {
      uri: path.basename(file),
      externalResourceFunction: (uri) => Promise.reject(new Error(`external ${uri}`)),
    });
    const issues = result.issues;
    report[file] = {
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      messages: issues.messages.map((m) => ({code: m.code, message: m.message,
                                             pointer: m.pointer, severity: m.severity})),
    };
  }
  process.stdout.write(JSON.stringify(report));
}

main().catch((e) => { console.error(e); process.exit(1); });
