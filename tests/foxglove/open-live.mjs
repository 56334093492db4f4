#!/usr/bin/env node
// open-live.mjs WS_URL LAYOUT.json SCREENSHOT.png
//
// Connects a real Foxglove Studio 1.48 (the @foxglove/studio-base UMD bundle, in headless Debian
// chromium) to a running fleet's live view (`fleet run --live`) with the run's layout, as a user
// does with Open connection → Foxglove WebSocket, and checks: Studio lists the run's topics, no
// console or page errors, and the 3D panel's picture changes while the run goes on (the cars
// move). Studio 1.48 offers only the subprotocol `foxglove.websocket.v1`.
//
// Prints one JSON object on stdout; progress on stderr; exits 1 if a check fails.
// Environment: CHROMIUM (default /usr/bin/chromium), FOXGLOVE_LIVE_TIMEOUT_S (default 60).

import { readFile, writeFile } from "node:fs/promises";
import { chromium } from "playwright-core";
import { PNG } from "pngjs";
import { startServer } from "./studio-server.mjs";

const CHROMIUM = process.env.CHROMIUM ?? "/usr/bin/chromium";
const TIMEOUT_MS = Number(process.env.FOXGLOVE_LIVE_TIMEOUT_S ?? 60) * 1000;
const VIEWPORT = { width: 1600, height: 1000 };
// Pixels of the 3D panel that must differ between two pictures 2 s apart: cars a few pixels
// wide that moved, and their trails.
const MIN_MOTION = 100;
const WANT_TOPICS = ["/scene", "/tf", "/plant/vehicles/1/state"];

const t0 = Date.now();
const log = (msg) => process.stderr.write(`[open-live ${((Date.now() - t0) / 1000).toFixed(1)}s] ${msg}\n`);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function differing(a, b) {
  const pa = PNG.sync.read(a);
  const pb = PNG.sync.read(b);
  let n = 0;
  for (let i = 0; i < Math.min(pa.data.length, pb.data.length); i += 4) {
    if (
      Math.abs(pa.data[i] - pb.data[i]) > 8 ||
      Math.abs(pa.data[i + 1] - pb.data[i + 1]) > 8 ||
      Math.abs(pa.data[i + 2] - pb.data[i + 2]) > 8
    ) {
      n++;
    }
  }
  return n;
}

async function main() {
  const [wsUrl, layoutPath, shotPath] = process.argv.slice(2);
  if (!wsUrl || !layoutPath || !shotPath) {
    process.stderr.write("usage: open-live.mjs WS_URL LAYOUT.json SCREENSHOT.png\n");
    process.exit(2);
  }
  const layout = JSON.parse(await readFile(layoutPath, "utf8"));
  const server = await startServer({ log });
  const browser = await chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: ["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
      "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
      "--disable-quic", "--disable-dev-shm-usage"],
  });
  const result = { ws: wsUrl, ok: false, consoleErrors: [], ignored: [] };
  try {
    server.setLayout("live", layout);
    const context = await browser.newContext({ viewport: VIEWPORT, deviceScaleFactor: 1 });
    // Everything but our loopback server and the live view is blocked: nothing waits on the
    // closed network.
    await context.route(
      (url) => !url.href.startsWith(server.url) && !url.href.startsWith("data:") && !url.href.startsWith("blob:"),
      (route) => {
        result.ignored.push(`blocked: ${route.request().url()}`);
        return route.abort("internetdisconnected");
      },
    );
    const page = await context.newPage();
    page.on("console", (msg) => {
      if (msg.type() !== "error") return;
      const text = msg.text();
      // Requests to hosts other than ours (fonts, telemetry) fail by design here.
      if (/https?:\/\/(?!127\.0\.0\.1|localhost)/.test(text) || /ERR_INTERNET_DISCONNECTED/.test(text)) {
        result.ignored.push(text);
      } else {
        result.consoleErrors.push(text);
      }
    });
    page.on("pageerror", (err) => result.consoleErrors.push(`pageerror: ${err.message}`));
    const q = new URLSearchParams({ ds: "foxglove-websocket", "ds.url": wsUrl, layoutId: "live" });
    await page.goto(`${server.url}/?${q}`, { waitUntil: "load", timeout: TIMEOUT_MS });

    // The topics, as Studio lists them once the server has advertised its channels.
    const end = Date.now() + TIMEOUT_MS;
    let text = "";
    while (Date.now() < end) {
      text = await page.evaluate(() => document.body.innerText).catch(() => "");
      if (WANT_TOPICS.every((t) => text.includes(t))) break;
      await sleep(250);
    }
    result.topics = WANT_TOPICS.filter((t) => text.includes(t));
    result.connected = result.topics.length === WANT_TOPICS.length;
    log(`topics listed: ${result.topics.join(", ") || "none"}`);

    // The 3D panel, twice, 2 s apart: the cars move between the two.
    const threeD = Object.keys(layout.configById ?? {}).find((id) => id.startsWith("3D!"));
    const panel = page.locator(`[data-testid="panel-mouseenter-container ${threeD}"]`).first();
    await panel.locator("canvas").first().waitFor({ state: "visible", timeout: Math.max(1000, end - Date.now()) });
    const box = await panel.boundingBox();
    await sleep(3000);
    const a = await page.screenshot({ clip: box });
    await sleep(2000);
    const b = await page.screenshot({ clip: box });
    result.motion = differing(a, b);
    await writeFile(shotPath, await page.screenshot({ fullPage: true }));
    result.screenshot = shotPath;
    result.ok = result.connected && result.motion >= MIN_MOTION && result.consoleErrors.length === 0;
    log(`3D panel: ${result.motion} pixels changed in 2 s; ${result.consoleErrors.length} console errors`);
  } catch (err) {
    result.error = err.stack ?? String(err);
  } finally {
    await browser.close().catch(() => {});
    await server.close();
  }
  process.stdout.write(JSON.stringify(result) + "\n");
  process.exit(result.ok ? 0 : 1);
}

await main();
