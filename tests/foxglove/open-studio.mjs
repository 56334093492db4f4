#!/usr/bin/env node
// open-studio.mjs MANIFEST.json
//
// Opens MCAP logs in a real Foxglove Studio 1.48 (@foxglove/studio-base UMD bundle) in headless
// Debian chromium, and checks each one: ready (DURATION and topic rates shown), no problems in
// the Problems tab, no console/page errors, the 3D panel draws the scene (pixel diff between a
// render with /scene visible and one with /scene hidden), and every Plot panel drew series.
//
// MANIFEST: [{"mcap": "/abs/a.mcap", "layout": "/abs/a.layout.json", "screenshot": "/abs/a.png",
//             "time": "1970-01-01T00:00:12.000000000Z"}, ...]   (time optional)
// Prints one JSON object per log on stdout; progress on stderr; exits 1 if any log fails.
//
// Environment: CHROMIUM (default /usr/bin/chromium), FOXGLOVE_LOG_TIMEOUT_S (default 90),
// FOXGLOVE_KEEP_SHOTS=1 also writes the hidden-scene render next to the screenshot.

import { readFile, writeFile, mkdir } from "node:fs/promises";
import path from "node:path";
import { chromium } from "playwright-core";
import { PNG } from "pngjs";
import { openIndexed } from "./check-mcap.mjs";
import { startServer } from "./studio-server.mjs";

const CHROMIUM = process.env.CHROMIUM ?? "/usr/bin/chromium";
const LOG_TIMEOUT_MS = Number(process.env.FOXGLOVE_LOG_TIMEOUT_S ?? 90) * 1000;
const KEEP_SHOTS = process.env.FOXGLOVE_KEEP_SHOTS === "1";
const VIEWPORT = { width: 1600, height: 1000 };
const SCENE_TOPIC = "/scene";
const MIN_3D_DIFF = 200;
const MAX_3D_RELOADS = 3;

const t0 = Date.now();
function log(msg) {
  process.stderr.write(`[open-studio ${((Date.now() - t0) / 1000).toFixed(1)}s] ${msg}\n`);
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// ---------------------------------------------------------------------------------------------
// time helpers

function nsToRfc3339(ns) {
  const sec = ns / 1_000_000_000n;
  const frac = ns % 1_000_000_000n;
  const iso = new Date(Number(sec) * 1000).toISOString().replace(/\.\d{3}Z$/, "");
  return `${iso}.${frac.toString().padStart(9, "0")}Z`;
}

async function summarize(mcapPath) {
  try {
    const { reader, readable } = await openIndexed(mcapPath);
    await readable.close();
    const st = reader.statistics;
    return {
      start: st?.messageStartTime,
      end: st?.messageEndTime,
      topics: [...new Set([...reader.channelsById.values()].map((c) => c.topic))].sort(),
    };
  } catch (err) {
    return { error: err.message };
  }
}

// ---------------------------------------------------------------------------------------------
// layout helpers

function hiddenSceneLayout(layout) {
  const copy = structuredClone(layout);
  for (const [id, cfg] of Object.entries(copy.configById ?? {})) {
    if (!id.startsWith("3D!")) continue;
    cfg.topics = cfg.topics ?? {};
    cfg.topics[SCENE_TOPIC] = { ...(cfg.topics[SCENE_TOPIC] ?? {}), visible: false };
  }
  return copy;
}

function panelIds(layout, prefix) {
  return Object.keys(layout.configById ?? {}).filter((id) => id.startsWith(prefix));
}

// ---------------------------------------------------------------------------------------------
// pixels

function decodePng(buf) {
  return PNG.sync.read(buf);
}

/** number of pixels that differ (any channel by more than 8) inside rect (page coordinates). */
function diffPixels(a, b, rect) {
  const x0 = Math.max(0, Math.floor(rect.x));
  const y0 = Math.max(0, Math.floor(rect.y));
  const x1 = Math.min(a.width, b.width, Math.ceil(rect.x + rect.width));
  const y1 = Math.min(a.height, b.height, Math.ceil(rect.y + rect.height));
  let n = 0;
  for (let y = y0; y < y1; y++) {
    for (let x = x0; x < x1; x++) {
      const i = (y * a.width + x) * 4;
      const j = (y * b.width + x) * 4;
      if (
        Math.abs(a.data[i] - b.data[j]) > 8 ||
        Math.abs(a.data[i + 1] - b.data[j + 1]) > 8 ||
        Math.abs(a.data[i + 2] - b.data[j + 2]) > 8
      ) {
        n++;
      }
    }
  }
  return n;
}

// ---------------------------------------------------------------------------------------------
// one page load

function isNetworkNoise(text, url, serverUrl) {
  // errors that are only about the closed network: requests to hosts other than our loopback server
  const hosts = [...`${text} ${url ?? ""}`.matchAll(/https?:\/\/([^/\s"'):]+)/g)].map((m) => m[1]);
  const foreign = hosts.filter((h) => h !== "127.0.0.1" && h !== "localhost");
  const ours = `${text} ${url ?? ""}`.includes(serverUrl);
  if (foreign.length > 0 && !ours) return true;
  if (/net::ERR_(NAME_NOT_RESOLVED|INTERNET_DISCONNECTED|CONNECTION_REFUSED|ADDRESS_UNREACHABLE|NETWORK_ACCESS_DENIED)/.test(text) && !ours) {
    return true;
  }
  return false;
}

async function loadOnce(browser, server, { mcapUrl, layoutId, layout, time, label, deadline, settleOn3D = false }) {
  server.setLayout(layoutId, layout);
  const context = await browser.newContext({ viewport: VIEWPORT, deviceScaleFactor: 1 });
  const allPanelTypes = ["3D", "Plot", "RosOut", "RawMessages", "StateTransitions", "Table", "map",
    "ImageViewPanel", "Image", "Gauge", "Indicator", "SourceInfo", "Tab", "DiagnosticSummary",
    "DiagnosticStatusPanel", "Parameters", "Publish", "Teleop", "TopicGraph", "GlobalVariableSliderPanel",
    "NodePlayground", "PlaybackPerformance", "LegacyPlot"];
  await context.addInitScript((types) => {
    try {
      localStorage.setItem("studio.profile-data", JSON.stringify({
        onboarding: { settingsTooltipShownForPanelTypes: types },
      }));
    } catch {}
  }, allPanelTypes);
  const page = await context.newPage();
  const consoleErrors = [];
  const ignored = [];
  const record = (kind, text, url) => {
    const entry = `${kind}: ${text}${url ? ` (${url})` : ""}`;
    if (isNetworkNoise(text, url, server.url)) ignored.push(entry);
    else consoleErrors.push(entry);
  };
  // console errors: the arguments serialized in the page (msg.text() truncates objects with "…")
  const pending = [];
  page.on("console", (msg) => {
    if (msg.type() !== "error") return;
    const where = msg.location()?.url;
    pending.push(
      Promise.all(
        msg.args().map((arg) =>
          arg.evaluate((v) => {
            if (v instanceof Error) return v.message;
            if (typeof v !== "object" || v === null) return String(v);
            try {
              return JSON.stringify(v, (_k, x) => (x instanceof Error ? `${x.name}: ${x.message}` : typeof x === "bigint" ? String(x) : x));
            } catch {
              return String(v);
            }
          }),
        ),
      )
        .then((parts) => parts.join(" "))
        .catch(() => msg.text())
        .then((text) => record("console", text || msg.text(), where)),
    );
  });
  page.on("pageerror", (err) => record("pageerror", err.stack?.split("\n").slice(0, 3).join(" | ") ?? String(err)));
  page.on("requestfailed", (req) => {
    const u = req.url();
    if (!u.startsWith(server.url)) ignored.push(`requestfailed: ${u} ${req.failure()?.errorText ?? ""}`);
  });
  // block everything that is not our server, so nothing waits on the closed network
  await context.route(
    (url) => !url.href.startsWith(server.url) && !url.href.startsWith("data:") && !url.href.startsWith("blob:"),
    (route) => {
      ignored.push(`blocked: ${route.request().url()}`);
      return route.abort("internetdisconnected");
    },
  );

  const q = new URLSearchParams();
  q.set("ds", "remote-file");
  q.set("ds.url", mcapUrl);
  q.set("layoutId", layoutId);
  if (time) q.set("time", time);
  const url = `${server.url}/?${q.toString()}`;
  const result = { consoleErrors, ignored };
  const started = Date.now();
  const remaining = () => Math.max(1000, deadline - Date.now());
  try {
    await page.goto(url, { waitUntil: "load", timeout: remaining() });
    // ready: DURATION with a value, and at least one "N Hz" topic rate. Stop waiting early when
    // errors were logged and 10 s went by without the page getting ready (e.g. a file without
    // message indexes never gets a duration).
    result.ready = false;
    const readyEnd = Math.min(deadline, Date.now() + 60_000);
    let firstErrorAt = null;
    while (Date.now() < readyEnd) {
      const ok = await page
        .evaluate(() => /DURATION\s*\n?\s*\d+:\d\d:\d\d\.\d+/i.test(document.body.innerText) && /\d\s*Hz/.test(document.body.innerText))
        .catch(() => false);
      if (ok) {
        result.ready = true;
        break;
      }
      if (consoleErrors.length > 0 && firstErrorAt === null) firstErrorAt = Date.now();
      if (firstErrorAt !== null && Date.now() - firstErrorAt > 10_000) break;
      await sleep(250);
    }
    const text = await page.evaluate(() => document.body.innerText);
    result.duration = /DURATION\s*\n?\s*(\d+:\d\d:\d\d\.\d+)/i.exec(text)?.[1] ?? null;
    // topic list rows: "<topic>\n<schema>\n<count>\n<rate> Hz"
    result.topicRates = Object.fromEntries(
      [...text.matchAll(/^(\/\S*)\n[^\n]+\n[\d,]+\n([\d.]+) Hz$/gm)].map((m) => [m[1], Number(m[2])]),
    );
    result.loadSeconds = (Date.now() - started) / 1000;

    // wait for the 3D panels to exist, then for the page to stop changing (render settle)
    const threeD = panelIds(layout, "3D!");
    for (const id of threeD) {
      await page
        .locator(`[data-testid="panel-mouseenter-container ${id}"] canvas`)
        .first()
        .waitFor({ state: "visible", timeout: Math.min(remaining(), 20_000) })
        .catch(() => {});
    }
    let clip;
    if (settleOn3D && threeD.length > 0) {
      const box = await page.locator(`[data-testid="panel-mouseenter-container ${threeD[0]}"]`).first().boundingBox().catch(() => null);
      if (box) clip = box;
    }
    result.shot = await settle(page, Math.min(remaining() - 5000, 25_000), clip);
    result.settleSeconds = (Date.now() - started) / 1000 - result.loadSeconds;
    // still ready after the render settled? (a player error after start-up clears DURATION and rates)
    const after = await page.evaluate(() => document.body.innerText);
    const durationAfter = /DURATION\s*\n?\s*(\d+:\d\d:\d\d\.\d+)/i.exec(after)?.[1] ?? null;
    const ratesAfter = [...after.matchAll(/^(\/\S*)\n[^\n]+\n[\d,]+\n([\d.]+) Hz$/gm)].length;
    if (!durationAfter || ratesAfter === 0) {
      result.ready = false;
      result.duration = durationAfter;
      if (ratesAfter === 0) result.topicRates = {};
    }

    // panel bounds
    result.rects = await page.evaluate(() => {
      const box = (e) => {
        const r = e.getBoundingClientRect();
        return { x: r.x, y: r.y, width: r.width, height: r.height };
      };
      const overlaps = (a, b) => a.x < b.x + b.width && b.x < a.x + a.width && a.y < b.y + b.height && b.y < a.y + a.height;
      const out = {};
      for (const el of document.querySelectorAll('[data-testid^="panel-mouseenter-container "]')) {
        const id = el.getAttribute("data-testid").slice("panel-mouseenter-container ".length);
        const canvases = [...el.querySelectorAll("canvas")].filter((c) => c.getBoundingClientRect().width > 0);
        canvases.sort((a, b) => box(b).width * box(b).height - box(a).width * box(a).height);
        const canvas = canvases[0];
        let chart = null;
        if (canvas) {
          const cb = box(canvas);
          // DOM overlays drawn over the canvas (legend, playback-time bars, buttons): masked out
          const mask = [];
          for (const e of el.querySelectorAll("*")) {
            if (e === canvas || e.contains(canvas) || canvas.contains(e)) continue;
            const b = box(e);
            if (b.width === 0 || b.height === 0 || !overlaps(b, cb)) continue;
            if (b.width * b.height > 0.6 * cb.width * cb.height) continue;
            if (getComputedStyle(e).visibility === "hidden") continue;
            mask.push(b);
          }
          // legend entries: name and swatch colour
          const legend = [];
          for (const name of el.querySelectorAll('[class*="-plotName"]')) {
            const icon = name.parentElement?.querySelector('[class*="-listIcon"] svg');
            legend.push({ name: name.innerText.trim(), color: icon ? getComputedStyle(icon).color : null });
          }
          chart = { ...cb, mask, legend };
        }
        out[id] = { ...box(el), text: el.innerText.slice(0, 2000), chart };
      }
      return out;
    });

    result.problems = await readProblems(page);
    await Promise.race([Promise.all(pending), sleep(3000)]);
    result.elapsed = (Date.now() - started) / 1000;
    log(`${label}: ready=${result.ready} duration=${result.duration} load ${result.loadSeconds.toFixed(1)}s, settle ${result.settleSeconds.toFixed(1)}s`);
  } finally {
    result.page = page;
    result.context = context;
  }
  return result;
}

/**
 * Screenshots until two consecutive screenshots (of clip, if given) are identical, or timeout.
 * Returns a full-page PNG buffer taken at the end.
 */
async function settle(page, timeoutMs, clip) {
  const end = Date.now() + Math.max(2000, timeoutMs);
  const shoot = () => page.screenshot(clip ? { clip } : { fullPage: true });
  let prev = await shoot();
  let stable = 0;
  await sleep(1000);
  while (Date.now() < end) {
    const cur = await shoot();
    if (cur.equals(prev)) {
      stable++;
      if (stable >= 2) break;
    } else {
      stable = 0;
    }
    prev = cur;
    await sleep(1000);
  }
  return clip ? page.screenshot({ fullPage: true }) : prev;
}

/** Reads the Problems tab: count badge, and each problem's message and details (from its modal). */
async function readProblems(page) {
  const out = { count: null, items: [] };
  const tab = page.getByRole("tab", { name: /^Problems/ });
  if ((await tab.count()) === 0) {
    out.error = "no Problems tab found";
    return out;
  }
  const label = (await tab.first().innerText()).trim();
  const m = /Problems\s*(\d+)?/.exec(label);
  out.count = m?.[1] ? Number(m[1]) : 0;
  if (out.count === 0) return out;
  await tab.first().click();
  const items = page.locator('[role="tabpanel"], .MuiList-root').locator("li .MuiListItemButton-root");
  await sleep(300);
  let buttons = page.locator("li >> .MuiListItemButton-root");
  const n = await buttons.count();
  for (let i = 0; i < n; i++) {
    const b = buttons.nth(i);
    const message = (await b.innerText()).trim();
    let details = null;
    try {
      await b.click({ timeout: 3000 });
      const dialog = page.getByRole("dialog");
      await dialog.first().waitFor({ state: "visible", timeout: 3000 });
      details = (await dialog.first().innerText()).trim();
      await page.keyboard.press("Escape");
      await dialog.first().waitFor({ state: "hidden", timeout: 3000 }).catch(() => {});
    } catch (err) {
      details = `(could not open details: ${err.message.split("\n")[0]})`;
    }
    out.items.push({ message, details });
  }
  void items;
  return out;
}

async function closeLoad(load) {
  await load?.context?.close().catch(() => {});
}

// ---------------------------------------------------------------------------------------------
// one log

async function checkLog(browser, server, entry, index) {
  const label = `#${index} ${path.basename(entry.mcap)}`;
  const deadline = Date.now() + LOG_TIMEOUT_MS;
  const out = { mcap: entry.mcap, layout: entry.layout, screenshot: entry.screenshot, ok: false };
  const failures = [];
  const layout = JSON.parse(await readFile(entry.layout, "utf8"));
  const summary = await summarize(entry.mcap);
  let time = entry.time;
  if (!time && summary.start !== undefined && summary.end !== undefined) {
    time = nsToRfc3339(summary.start + ((summary.end - summary.start) * 8n) / 10n);
  }
  out.time = time ?? null;
  const mcapUrl = server.addFile(path.resolve(entry.mcap));
  const baseId = `fleet-${index}`;

  // 1. the hidden-scene render (the reference for the 3D diff)
  log(`${label}: loading with ${SCENE_TOPIC} hidden`);
  const hidden = await loadOnce(browser, server, {
    mcapUrl, layoutId: `${baseId}-hidden`, layout: hiddenSceneLayout(layout), time, label: `${label} hidden`, deadline, settleOn3D: true,
  });
  await closeLoad(hidden);

  // 2. the visible render, reloaded up to MAX_3D_RELOADS times if the 3D panel missed its backfill
  let visible;
  const threeD = panelIds(layout, "3D!");
  const attempts = [];
  for (let attempt = 0; attempt <= MAX_3D_RELOADS; attempt++) {
    if (visible) await closeLoad(visible);
    if (Date.now() > deadline - 10_000 && visible) break;
    log(`${label}: loading with ${SCENE_TOPIC} visible${attempt ? ` (reload ${attempt})` : ""}`);
    visible = await loadOnce(browser, server, {
      mcapUrl, layoutId: `${baseId}-visible-${attempt}`, layout, time, label: `${label} visible`, deadline,
    });
    const a = decodePng(visible.shot);
    const b = decodePng(hidden.shot);
    const diffs = {};
    for (const id of threeD) {
      const rect = visible.rects[id];
      diffs[id] = rect ? diffPixels(a, b, rect) : null;
    }
    attempts.push(diffs);
    const allDrawn = threeD.every((id) => (diffs[id] ?? 0) > MIN_3D_DIFF);
    const fatal = visible.consoleErrors.some((e) => e.startsWith("pageerror:") || e.includes("Player problem global-error"));
    if (allDrawn || threeD.length === 0 || !visible.ready || !hidden.ready || fatal) break;
    log(`${label}: 3D diff ${JSON.stringify(diffs)} <= ${MIN_3D_DIFF}; reloading`);
  }

  out.ready = visible.ready && hidden.ready;
  out.duration = visible.duration;
  out.topicRates = visible.topicRates;
  out.summaryTopics = summary.topics ?? null;
  if (summary.error) out.summaryError = summary.error;
  if (!out.ready) failures.push("not ready: no DURATION and topic rates shown");
  if (summary.topics) {
    out.topicsWithoutRate = summary.topics.filter((t) => !(t in (visible.topicRates ?? {})));
  }

  // problems (union over both loads, by message+details)
  const seen = new Map();
  for (const p of [...(visible.problems.items ?? []), ...(hidden.problems.items ?? [])]) {
    seen.set(`${p.message}\n${p.details}`, p);
  }
  out.problems = {
    count: Math.max(visible.problems.count ?? 0, hidden.problems.count ?? 0),
    items: [...seen.values()],
    ...(visible.problems.error ? { error: visible.problems.error } : {}),
  };
  if (visible.problems.count === null) failures.push(`problems tab: ${visible.problems.error}`);
  if (out.problems.count > 0) failures.push(`${out.problems.count} problem(s) listed`);

  // console errors (union, in order)
  const errs = [...new Set([...visible.consoleErrors, ...hidden.consoleErrors])];
  out.consoleErrors = errs;
  out.ignoredNetworkErrors = [...new Set([...hidden.ignored, ...visible.ignored])];
  if (errs.length > 0) failures.push(`${errs.length} console/page error(s)`);

  // 3D
  const lastDiffs = attempts[attempts.length - 1] ?? {};
  out.threeD = threeD.map((id) => ({
    panel: id,
    diffPixels: lastDiffs[id],
    ok: (lastDiffs[id] ?? 0) > MIN_3D_DIFF,
  }));
  out.threeDReloads = attempts.length - 1;
  if (threeD.length === 0) failures.push("layout has no 3D panel");
  for (const t of out.threeD) if (!t.ok) failures.push(`3D panel ${t.panel}: only ${t.diffPixels} pixels differ with ${SCENE_TOPIC} hidden`);

  // plots
  const img = decodePng(visible.shot);
  out.plots = panelIds(layout, "Plot!").map((id) => judgePlot(id, visible.rects[id], img, layout.configById[id]));
  for (const p of out.plots) if (!p.ok) failures.push(`plot ${p.panel}: ${p.reason}`);

  // screenshot (visible-scene render)
  if (entry.screenshot) {
    await mkdir(path.dirname(entry.screenshot), { recursive: true });
    await writeFile(entry.screenshot, visible.shot);
    if (KEEP_SHOTS) await writeFile(entry.screenshot.replace(/(\.png)?$/, ".hidden.png"), hidden.shot);
  }
  await closeLoad(visible);

  out.seconds = (Date.now() - (deadline - LOG_TIMEOUT_MS)) / 1000;
  out.failures = failures;
  out.ok = failures.length === 0;
  return out;
}

function hue(r, g, b) {
  const max = Math.max(r, g, b), min = Math.min(r, g, b), d = max - min;
  if (d === 0) return 0;
  let h;
  if (max === r) h = ((g - b) / d) % 6;
  else if (max === g) h = (b - r) / d + 2;
  else h = (r - g) / d + 4;
  return (h * 60 + 360) % 360;
}

function parseRgb(css) {
  const m = /rgba?\(\s*(\d+)[,\s]+(\d+)[,\s]+(\d+)/.exec(css ?? "");
  return m ? [Number(m[1]), Number(m[2]), Number(m[3])] : null;
}

/**
 * Counts, inside the plot's chart canvas minus the DOM overlays on it (legend, time bars),
 * the saturated pixels (any series) and, per legend entry, the pixels close to its colour.
 * A plot passes if it drew any series pixels (> 100) and does not say "waiting for data".
 */
function judgePlot(id, rect, img, config) {
  const enabled = (config?.paths ?? []).filter((p) => p.enabled !== false).map((p) => p.value);
  if (!rect) return { panel: id, paths: enabled, ok: false, reason: "panel not found on the page" };
  const chart = rect.chart;
  const waiting = /waiting for data|no data|unknown topic/i.exec(rect.text)?.[0] ?? null;
  if (!chart) return { panel: id, paths: enabled, ok: false, reason: "no chart canvas", text: rect.text.slice(0, 300) };
  const inMask = (x, y) => chart.mask.some((m) => x >= m.x && x < m.x + m.width && y >= m.y && y < m.y + m.height);
  // series lines are drawn darker than their legend swatch, so pixels are matched to legend
  // entries by hue (nearest within 15 degrees); entries with near hues share pixels ambiguously.
  const hues = chart.legend.map((l) => {
    const c = parseRgb(l.color);
    return c ? hue(c[0], c[1], c[2]) : null;
  });
  const perSeries = chart.legend.map(() => 0);
  let coloured = 0;
  const x0 = Math.max(0, Math.floor(chart.x)), y0 = Math.max(0, Math.floor(chart.y));
  const x1 = Math.min(img.width, Math.ceil(chart.x + chart.width)), y1 = Math.min(img.height, Math.ceil(chart.y + chart.height));
  for (let y = y0; y < y1; y++) {
    for (let x = x0; x < x1; x++) {
      if (inMask(x, y)) continue;
      const i = (y * img.width + x) * 4;
      const r = img.data[i], g = img.data[i + 1], b = img.data[i + 2];
      if (Math.max(r, g, b) - Math.min(r, g, b) <= 60) continue;
      coloured++;
      const h = hue(r, g, b);
      let best = -1, bestD = 15;
      hues.forEach((hh, k) => {
        if (hh === null) return;
        const d = Math.min(Math.abs(hh - h), 360 - Math.abs(hh - h));
        if (d < bestD) { bestD = d; best = k; }
      });
      if (best >= 0) perSeries[best]++;
    }
  }
  const series = chart.legend.map((l, k) => ({ name: l.name, color: l.color, pixels: perSeries[k] }));
  const ok = coloured > 100 && !waiting;
  return {
    panel: id,
    paths: enabled,
    seriesPixels: coloured,
    series,
    seriesWithoutPixels: series.filter((s) => s.pixels < 10).map((s) => s.name),
    ...(waiting ? { waiting } : {}),
    ok,
    ...(ok ? {} : { reason: waiting ? `panel says "${waiting}"` : `only ${coloured} coloured pixels in the chart` }),
  };
}

// ---------------------------------------------------------------------------------------------

async function main() {
  const manifestPath = process.argv[2];
  if (!manifestPath) {
    process.stderr.write("usage: node open-studio.mjs MANIFEST.json\n");
    process.exit(2);
  }
  const manifest = JSON.parse(await readFile(manifestPath, "utf8"));
  if (!Array.isArray(manifest) || manifest.length === 0) throw new Error("manifest must be a non-empty JSON array");
  const server = await startServer({ log });
  log(`server on ${server.url}; launching ${CHROMIUM}`);
  const browser = await chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: [
      "--no-sandbox",
      "--disable-gpu",
      "--use-angle=swiftshader",
      "--enable-unsafe-swiftshader",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
      "--disable-quic",
      "--disable-dev-shm-usage",
    ],
  });
  let failed = false;
  try {
    for (let i = 0; i < manifest.length; i++) {
      const entry = manifest[i];
      let result;
      try {
        result = await Promise.race([
          checkLog(browser, server, entry, i),
          sleep(LOG_TIMEOUT_MS + 15_000).then(() => {
            throw new Error(`timed out after ${LOG_TIMEOUT_MS / 1000 + 15} s`);
          }),
        ]);
      } catch (err) {
        result = { mcap: entry.mcap, layout: entry.layout, ok: false, error: err.stack ?? String(err) };
      }
      if (!result.ok) failed = true;
      log(`#${i} ${path.basename(entry.mcap)}: ${result.ok ? "OK" : "FAIL"} in ${result.seconds ?? "?"} s`);
      process.stdout.write(JSON.stringify(result) + "\n");
    }
  } finally {
    await browser.close().catch(() => {});
    await server.close();
  }
  process.exit(failed ? 1 : 0);
}

await main();
