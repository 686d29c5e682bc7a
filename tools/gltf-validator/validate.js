#!/usr/bin/env node
// Validates a glTF / GLB file with the Khronos glTF validator and prints its report as JSON.
// Exit status: 0 when the report has no errors, 1 when it has errors, 2 when the file cannot be
// read or the validator cannot run.
//   node tools/gltf-validator/validate.js FILE.glb
'use strict';
const fs = require('fs');
const path = require('path');

if (process.argv.length !== 3) {
  console.error('usage: validate.js FILE.glb|FILE.gltf');
  process.exit(2);
}
const file = process.argv[2];
let validator;
try {
  validator = require('gltf-validator');
} catch (e) {
  console.error(`validate.js: the gltf-validator package is not installed (run: npm ci --prefix ${__dirname})`);
  process.exit(2);
}
let bytes;
try {
  bytes = fs.readFileSync(file);
} catch (e) {
  console.error(`validate.js: cannot read ${file}: ${e.message}`);
  process.exit(2);
}
validator
  .validateBytes(new Uint8Array(bytes), {
    uri: path.basename(file),
    maxIssues: 100,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(data));
      }),
  })
  .then((report) => {
    console.log(JSON.stringify(report, null, 2));
    process.exit(report.issues.numErrors > 0 ? 1 : 0);
  })
  .catch((error) => {
    console.error(`validate.js: ${file}: ${error}`);
    process.exit(2);
  });
