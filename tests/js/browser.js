// A headless Chromium (Debian's /usr/bin/chromium, through playwright-core) driven line by line:
// each line on stdin is one JSON command, each answer one JSON line on stdout.
//   {"op": "goto", "url": U}                       open a page (file:// or the edit server)
//   {"op": "eval", "js": EXPR}                     the value of a JavaScript expression (awaited)
//   {"op": "wait", "js": EXPR, "timeout": MS}      until the expression is truthy; its value
//   {"op": "drag", "from": [x, y], "to": [x, y], "shift": B, "steps": N}   canvas CSS pixels
//   {"op": "fill", "selector": S, "value": V}      type into an input and fire its change event
//   {"op": "shot", "path": P}                      a PNG of the whole page
//   {"op": "log"}                                  requests, console errors and page errors so far
//   {"op": "close"}
const readline = require("readline");
const { launch } = require("./chromium");

(async () => {
  const [w, h] = process.argv.slice(2).map(Number);
  const { context, close } = await launch(w || 800, h || 600, { acceptDownloads: true });
  const page = context.pages()[0] || await context.newPage();
  const log = { requests: [], console: [], pageErrors: [] };
  page.on("request", (r) => log.requests.push(r.url()));
  page.on("console", (m) => { if (m.type() === "error") log.console.push(m.text()); });
  page.on("pageerror", (e) => log.pageErrors.push(String(e)));
  const reply = (obj) => process.stdout.write(JSON.stringify(obj) + "\n");
  const rl = readline.createInterface({ input: process.stdin });
  for await (const line of rl) {
    if (!line.trim()) continue;
    const cmd = JSON.parse(line);
    try {
      if (cmd.op === "goto") {
        await page.goto(cmd.url);
        await page.waitForFunction(() => window.bipcad && (window.bipcad.ready || window.bipcad.error), null,
                                   { timeout: 60000 });
        reply({ ok: true, value: await page.evaluate(() => window.bipcad.error) });
      } else if (cmd.op === "eval") {
        reply({ ok: true, value: await page.evaluate(cmd.js) });
      } else if (cmd.op === "wait") {
        // polled with evaluate (waitForFunction with a string is an eval, which the page's CSP forbids)
        const until = Date.now() + (cmd.timeout || 20000);
        let value = await page.evaluate(cmd.js);
        while (!value && Date.now() < until) {
          await page.waitForTimeout(50);
          value = await page.evaluate(cmd.js);
        }
        if (!value) throw new Error("timed out waiting for " + cmd.js);
        reply({ ok: true, value: value });
      } else if (cmd.op === "drag") {
        const box = await page.locator("#canvas").boundingBox();
        if (cmd.shift) await page.keyboard.down("Shift");
        await page.mouse.move(box.x + cmd.from[0], box.y + cmd.from[1]);
        await page.mouse.down();
        await page.mouse.move(box.x + cmd.to[0], box.y + cmd.to[1], { steps: cmd.steps || 5 });
        await page.mouse.up();
        if (cmd.shift) await page.keyboard.up("Shift");
        reply({ ok: true });
      } else if (cmd.op === "fill") {
        await page.locator(cmd.selector).fill(String(cmd.value));
        await page.locator(cmd.selector).dispatchEvent("change");
        reply({ ok: true });
      } else if (cmd.op === "shot") {
        await page.screenshot({ path: cmd.path });
        reply({ ok: true });
      } else if (cmd.op === "log") {
        reply({ ok: true, value: log });
      } else if (cmd.op === "close") {
        reply({ ok: true });
        break;
      } else {
        reply({ ok: false, error: "unknown op " + cmd.op });
      }
    } catch (e) {
      reply({ ok: false, error: String(e) });
    }
  }
  await close();
  process.exit(0);
})().catch((e) => { process.stderr.write(String(e.stack || e) + "\n"); process.exit(1); });
