// The HTML outputs of an executed notebook in headless Chromium (Debian's /usr/bin/chromium, playwright-core).
// usage: node notebook_shots.js PAGE.html OUTDIR PLAN.json [WIDTH]
// PAGE holds the outputs as a notebook frontend shows them (each in its own element); PLAN is a list, per
// iframe in the page's order, of the t values to draw. Per iframe: waits for its viewer (window.bipcad
// inside the frame), records its info, the t it opened at and which controls of the bar are shown, then
// per t sets it and writes OUTDIR/frame<i>_shot<j>.png (the canvas) with the matrices and weights. Prints
// one JSON object; every request the page and its frames made, console errors and page errors included.
const path = require("path");
const fs = require("fs");
const { launch } = require("./chromium");

(async () => {
  const [page_, outdir, planFile, w] = process.argv.slice(2);
  const plan = JSON.parse(fs.readFileSync(planFile, "utf8"));
  const { context, close } = await launch(Number(w || 800), 900);
  const out = { requests: [], console: [], pageErrors: [], frames: [] };
  try {
    const page = context.pages()[0] || await context.newPage();
    page.on("request", (r) => out.requests.push(r.url()));
    page.on("console", (m) => { if (m.type() === "error" || m.type() === "warning") out.console.push(m.text()); });
    page.on("pageerror", (e) => out.pageErrors.push(String(e)));
    out.url = "file://" + path.resolve(page_);
    await page.goto(out.url);
    const iframes = await page.$$("iframe");
    out.iframes = iframes.length;
    for (const [i, times] of plan.entries()) {
      const el = iframes[i];
      await el.scrollIntoViewIfNeeded();
      const frame = await el.contentFrame();
      await frame.waitForFunction(() => window.bipcad && (window.bipcad.ready || window.bipcad.error), null,
                                  { timeout: 60000 });
      const got = await frame.evaluate(() => ({
        error: window.bipcad.error, info: window.bipcad.info, opened: window.bipcad.getT(),
        shown: ["play", "t", "tval", "reset"].filter((id) => getComputedStyle(document.getElementById(id)).display !== "none"),
        sandboxed: (() => { try { return window.parent.document && false; } catch (e) { return true; } })() }));
      got.sandbox = await el.getAttribute("sandbox");
      got.shots = [];
      for (const [j, t] of times.entries()) {
        const weights = await frame.evaluate((t) => window.bipcad.setT(t), t);
        const matrices = await frame.evaluate(() => window.bipcad.matrices());
        const file = path.join(outdir, `frame${i}_shot${j}.png`);
        await frame.locator("#canvas").screenshot({ path: file });
        got.shots.push({ t: t, weights: weights, matrices: matrices, file: file });
      }
      out.frames.push(got);
    }
  } finally {
    await close();
  }
  console.log(JSON.stringify(out));
})().catch((err) => { console.error(String(err && err.stack || err)); process.exit(1); });
