// Debian's headless Chromium through playwright-core, as every test script here launches it.
const path = require("path");
const fs = require("fs");
const { chromium } = require("playwright-core");

const FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync",
  "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-dev-shm-usage"];

// A persistent context in a fresh profile folder (removed by close()), viewport width x height.
async function launch(width, height, extra = {}) {
  const userDir = fs.mkdtempSync(path.join(require("os").tmpdir(), "bipcad-chromium-"));
  const context = await chromium.launchPersistentContext(userDir, Object.assign({
    executablePath: process.env.BIPCAD_CHROMIUM || "/usr/bin/chromium", headless: true, args: FLAGS,
    viewport: { width: width, height: height }, deviceScaleFactor: 1 }, extra));
  const close = async () => { await context.close(); fs.rmSync(userDir, { recursive: true, force: true }); };
  return { context, close };
}

module.exports = { launch, FLAGS };
