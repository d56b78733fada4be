// Drive the bipcad HTML viewer in headless Chromium (Debian's /usr/bin/chromium) with playwright-core.
// usage: node viewer_shots.js PAGE.html OUTDIR T1,T2,...  [WIDTH HEIGHT]
// Writes OUTDIR/shot_<i>.png (the canvas) per t and prints one JSON object: the page's info,
// weights and matrices per t, every request the page made, console errors.
const path = require("path");
const fs = require("fs");
const { launch } = require("./chromium");

(async () => {
  const [page_, outdir, tlist, w, h] = process.argv.slice(2);
  const width = Number(w || 640), height = Number(h || 480);
  const { context, close } = await launch(width, height + 48);
  const out = { requests: [], console: [], pageErrors: [], shots: [] };
  try {
    const page = context.pages()[0] || await context.newPage();
    page.on("request", (r) => out.requests.push(r.url()));
    page.on("console", (m) => { if (m.type() === "error" || m.type() === "warning") out.console.push(m.text()); });
    page.on("pageerror", (e) => out.pageErrors.push(String(e)));
    const url = "file://" + path.resolve(page_);
    out.url = url;
    await page.goto(url);
    await page.waitForFunction(() => window.bipcad && (window.bipcad.ready || window.bipcad.error), null,
                               { timeout: 30000 });
    out.error = await page.evaluate(() => window.bipcad.error);
    out.info = await page.evaluate(() => window.bipcad.info);
    const canvas = page.locator("#canvas");
    for (const [i, t] of tlist.split(",").map(Number).entries()) {
      const weights = await page.evaluate((t) => window.bipcad.setT(t), t);
      const matrices = await page.evaluate(() => window.bipcad.matrices());
      const file = path.join(outdir, `shot_${i}.png`);
      await canvas.screenshot({ path: file });
      out.shots.push({ t: t, weights: weights, allWeights: await page.evaluate((t) => window.bipcad.weights(t), t),
                       matrices: matrices, file: file });
    }
    // the controls a person uses: drag to orbit, wheel to zoom, the play button, the slider
    const box = await canvas.boundingBox();
    const before = await page.evaluate(() => window.bipcad.resetCamera());
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.down();
    await page.mouse.move(box.x + box.width / 2 + 60, box.y + box.height / 2 + 20, { steps: 4 });
    await page.mouse.up();
    await page.waitForTimeout(50);
    const dragged = await page.evaluate(() => window.bipcad.matrices());
    await page.mouse.wheel(0, 300);
    await page.waitForTimeout(50);
    const zoomed = await page.evaluate(() => window.bipcad.matrices());
    await page.evaluate(() => window.bipcad.setT(window.bipcad.info.domain[0]));
    await page.click("#play");
    await page.waitForTimeout(400);
    const playing = await page.locator("#play").textContent();
    await page.click("#play");
    const tPlayed = await page.evaluate(() => window.bipcad.getT());
    await page.locator("#t").fill("500");
    const tSlider = await page.evaluate(() => window.bipcad.getT());
    out.interaction = { before: before, dragged: dragged, zoomed: zoomed, playing: playing, tPlayed: tPlayed,
                        tSlider: tSlider, label: await page.locator("#tval").textContent() };
  } finally {
    await close();
  }
  console.log(JSON.stringify(out));
})().catch((err) => { console.error(String(err && err.stack || err)); process.exit(1); });
