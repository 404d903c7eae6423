// Validate a .glb with Khronos' glTF-Validator and print its report as JSON.
// Usage: node validate_gltf.js FILE.glb   (NODE_PATH must reach the gltf-validator package)
const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

const file = process.argv[2];
const data = new Uint8Array(fs.readFileSync(file));
validator
  .validateBytes(data, { uri: path.basename(file), maxIssues: 100 })
  .then((report) => console.log(JSON.stringify(report)))
  .catch((error) => {
    console.error(`glTF validation failed for ${file}: ${error}`);
    process.exit(1);
  });
