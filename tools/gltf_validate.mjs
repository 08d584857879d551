#!/usr/bin/env node
// Validate a .glb/.gltf with the Khronos glTF validator (npm gltf-validator).
//
//   node tools/gltf_validate.mjs FILE [--json]
//
// Prints the error/warning/info/hint counts and every message (or, with --json,
// one JSON object: {"uri", "validator", "errors", "warnings", "infos", "hints",
// "messages": [{"code", "severity", "pointer", "message"}]}).
// Exit status: 0 = no errors, 1 = errors found, 2 = bad usage / unreadable file.
// External .bin/.png URIs of a .gltf are resolved beside the file.
import fs from "node:fs";
import path from "node:path";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const SEVERITY = ["Error", "Warning", "Information", "Hint"];

const args = process.argv.slice(2);
const asJson = args.includes("--json");
const files = args.filter((a) => a !== "--json");
if (files.length !== 1) {
  console.error("usage: node tools/gltf_validate.mjs FILE.glb|FILE.gltf [--json]");
  process.exit(2);
}
const file = files[0];

let validator;
try {
  validator = require("gltf-validator");
} catch (err) {
  console.error("gltf-validator is not installed: run `npm install` in the repository root");
  process.exit(2);
}

let bytes;
try {
  bytes = new Uint8Array(fs.readFileSync(file));
} catch (err) {
  console.error(`${file}: cannot read (${err.message})`);
  process.exit(2);
}

const options = {
  uri: path.basename(file),
  maxIssues: 0, // report everything
  writeTimestamp: false,
  externalResourceFunction: (uri) =>
    new Promise((resolve, reject) => {
      const full = path.resolve(path.dirname(file), decodeURIComponent(uri));
      fs.readFile(full, (err, data) => (err ? reject(err.toString()) : resolve(new Uint8Array(data))));
    }),
};

try {
  const report = await validator.validateBytes(bytes, options);
  const issues = report.issues;
  const messages = issues.messages.map((m) => ({
    code: m.code,
    severity: SEVERITY[m.severity] ?? String(m.severity),
    pointer: m.pointer ?? (m.offset !== undefined ? `@${m.offset}` : ""),
    message: m.message,
  }));
  const summary = {
    uri: file,
    validator: `${report.validatorVersion}`,
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    hints: issues.numHints,
    messages,
  };
  if (asJson) {
    console.log(JSON.stringify(summary));
  } else {
    console.log(`${file}: ${summary.errors} errors, ${summary.warnings} warnings, ` +
      `${summary.infos} infos, ${summary.hints} hints (glTF validator ${summary.validator})`);
    for (const m of messages) console.log(`  ${m.severity} ${m.code} ${m.pointer}: ${m.message}`);
  }
  process.exit(summary.errors > 0 ? 1 : 0);
} catch (err) {
  // Rejection: the validator could not even detect the format (not glTF/GLB).
  const msg = String(err);
  if (asJson) {
    console.log(JSON.stringify({ uri: file, validator: validator.version(), errors: 1, warnings: 0,
      infos: 0, hints: 0, messages: [{ code: "UNREADABLE", severity: "Error", pointer: "", message: msg }] }));
  } else {
    console.log(`${file}: not a glTF/GLB asset: ${msg}`);
  }
  process.exit(1);
}
