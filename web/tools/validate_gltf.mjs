// Validates GLB/glTF files with the Khronos glTF validator (npm gltf-validator).
//   node web/tools/validate_gltf.mjs [--json REPORT.json] FILE...
// Prints each file's error/warning/info/hint counts and every message; exits 1 when any file
// has an error or a warning (infos and hints are printed, not failed), 2 on bad usage.
import { readFile, writeFile } from 'node:fs/promises';
import { basename } from 'node:path';
import validator from 'gltf-validator';

const args = process.argv.slice(2);
let reportPath = null;
if (args[0] === '--json') {
  reportPath = args[1];
  args.splice(0, 2);
}
if (args.length === 0) {
  console.error('usage: node validate_gltf.mjs [--json REPORT.json] FILE...');
  process.exit(2);
}

const severities = ['error', 'warning', 'info', 'hint'];
let failed = false;
const reports = {};
for (const file of args) {
  const bytes = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(bytes, { uri: basename(file), maxIssues: 0 });
  const n = report.issues;
  console.log(`${file}: ${n.numErrors} errors, ${n.numWarnings} warnings, ${n.numInfos} infos, ` +
              `${n.numHints} hints (validator ${report.validatorVersion})`);
  for (const m of n.messages)
    console.log(`  ${severities[m.severity] ?? m.severity} ${m.code} ${m.pointer ?? ''}: ${m.message}`);
  const info = report.info ?? {};
  console.log(`  info: ${info.drawCallCount ?? '?'} draw calls, ${info.totalVertexCount ?? '?'} vertices, ` +
              `${info.totalTriangleCount ?? '?'} triangles, max ${info.maxAttributes ?? '?'} attributes, ` +
              `animations ${info.animationCount ?? 0}, hasSkins ${info.hasSkins}, hasMorphTargets ${info.hasMorphTargets}, ` +
              `hasTextures ${info.hasTextures}`);
  if (n.numErrors > 0 || n.numWarnings > 0) failed = true;
  reports[file] = report;
}
if (reportPath) await writeFile(reportPath, JSON.stringify(reports, null, 2));
process.exit(failed ? 1 : 0);
