// Validates one glTF/GLB file with the Khronos glTF-Validator and prints its report as JSON on
// stdout. Exit 0 when the report has no errors, 1 when it has, 2 when the file cannot be read.
// Usage: node .ci/validate-gltf.mjs FILE.glb   (after `npm ci --prefix .ci`)
import { readFile } from "node:fs/promises";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const validator = require("gltf-validator");

const path = process.argv[2];
if (!path) {
  console.error("usage: node validate-gltf.mjs FILE.glb");
  process.exit(2);
}
let bytes;
try {
  bytes = new Uint8Array(await readFile(path));
} catch (e) {
  console.error(`cannot read ${path}: ${e.message}`);
  process.exit(2);
}
const report = await validator.validateBytes(bytes, {
  uri: path,
  maxIssues: 1000,
  // A GLB carries its buffer; any external reference is an error of the file itself.
  externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri}`)),
});
console.log(JSON.stringify(report, null, 2));
process.exit(report.issues.numErrors === 0 ? 0 : 1);
