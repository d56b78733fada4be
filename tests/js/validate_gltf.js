// Validate glTF files with the Khronos glTF validator (npm gltf-validator).
// usage: node validate_gltf.js FILE...   prints one JSON report per file, one per line
const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

(async () => {
  for (const file of process.argv.slice(2)) {
    const bytes = new Uint8Array(fs.readFileSync(file));
    const report = await validator.validateBytes(bytes, { uri: path.basename(file), maxIssues: 1000 });
    console.log(JSON.stringify(report));
  }
})().catch((err) => { console.error(String(err)); process.exit(1); });
