// The Khronos glTF validator on one .glb / .gltf file: prints its JSON report on stdout.
// Usage: node tools/gltf_validator/validate.js FILE   (after: npm ci --prefix tools/gltf_validator)
const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

const file = process.argv[2];
const folder = path.dirname(file);
validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
  uri: path.basename(file),
  maxIssues: 200,
  // A .gltf's .bin and images, next to it.
  externalResourceFunction: (uri) => new Promise((resolve, reject) => {
    fs.readFile(path.join(folder, decodeURIComponent(uri)), (error, data) => error ? reject(error) : resolve(new Uint8Array(data)));
  }),
}).then((report) => {
  process.stdout.write(JSON.stringify(report));
}).catch((error) => {
  process.stderr.write(`gltf-validator failed: ${error}\n`);
  process.exit(1);
});
