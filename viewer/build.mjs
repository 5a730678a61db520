// Bundles the viewer into a folder the daemon serves as it is (flat names, no subfolders):
//   node build.mjs OUT_DIR   ->   OUT_DIR/index.html, OUT_DIR/style.css, OUT_DIR/viewer.js
// viewer.js is src/main.js with three.js, minified into one classic script. cmake/Viewer.cmake
// runs this into <build>/share/ego3dpose/viewer; `npm run build` writes dist/.
import { copyFile, mkdir } from 'node:fs/promises';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import * as esbuild from 'esbuild';

const here = path.dirname(fileURLToPath(import.meta.url));

async function main() {
  const [outArg, ...rest] = process.argv.slice(2);
  if (!outArg || rest.length > 0) {
    console.error('usage: node build.mjs OUT_DIR');
    process.exit(2);
  }
  const outDir = path.resolve(outArg);
  await mkdir(outDir, { recursive: true });
  const common = {
    bundle: true,
    minify: true,
    logLevel: 'warning',
    absWorkingDir: here,
    // Keeps three.js's licence notice, at the end of the file.
    legalComments: 'eof',
  };
  await Promise.all([
    esbuild.build({
      ...common,
      entryPoints: [path.join(here, 'src/main.js')],
      outfile: path.join(outDir, 'viewer.js'),
      format: 'iife',
      target: ['es2020'],
    }),
    esbuild.build({
      ...common,
      entryPoints: [path.join(here, 'style.css')],
      outfile: path.join(outDir, 'style.css'),
    }),
    copyFile(path.join(here, 'index.html'), path.join(outDir, 'index.html')),
  ]);
}

main().catch((err) => {
  console.error(`viewer build: ${err.message || err}`);
  process.exit(1);
});
