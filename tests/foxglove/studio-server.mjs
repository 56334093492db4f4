// A small loopback HTTP server for open-studio.mjs: serves the host page, the React 17 UMD
// bundles, the @foxglove/studio-base 1.48 UMD bundle (assets/), per-load layouts as JSON, and
// MCAP files with HTTP Range support.

import http from "node:http";
import { createReadStream } from "node:fs";
import { stat } from "node:fs/promises";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const nm = path.join(here, "node_modules");

const STATIC_ROOTS = {
  "/assets/": path.join(nm, "@foxglove/studio-base/assets"),
  "/react/": path.join(nm, "react/umd"),
  "/react-dom/": path.join(nm, "react-dom/umd"),
};

const MIME = {
  ".js": "text/javascript; charset=utf-8",
  ".html": "text/html; charset=utf-8",
  ".json": "application/json",
  ".wasm": "application/wasm",
  ".png": "image/png",
  ".svg": "image/svg+xml",
  ".woff": "font/woff",
  ".woff2": "font/woff2",
  ".ttf": "font/ttf",
  ".css": "text/css",
  ".mcap": "application/octet-stream",
};

export const HOST_HTML = `<!doctype html>
<html>
<head>
<meta charset="utf-8">
<title>fleet foxglove harness</title>
<style>html,body,#root{margin:0;padding:0;width:100%;height:100%;overflow:hidden}</style>
</head>
<body>
<div id="root"></div>
<script src="/react/react.production.min.js"></script>
<script src="/react-dom/react-dom.production.min.js"></script>
<script>window.react = window.React; window["react-dom"] = window.ReactDOM; window.FoxgloveStudio = {};</script>
<script src="/assets/index.js"></script>
<script>
(async () => {
  const params = new URLSearchParams(location.search);
  const layoutId = params.get("layoutId");
  const layouts = new Map();
  if (layoutId) {
    const res = await fetch("/layouts/" + encodeURIComponent(layoutId) + ".json");
    if (!res.ok) throw new Error("harness: cannot fetch layout " + layoutId + ": " + res.status);
    const data = await res.json();
    layouts.set(layoutId, {
      id: layoutId,
      name: "fleet " + layoutId,
      permission: "CREATOR_WRITE",
      baseline: { data, savedAt: new Date(0).toISOString() },
      working: undefined,
      syncInfo: undefined,
    });
  }
  const layoutStorage = {
    async list() { return [...layouts.values()]; },
    async get(_ns, id) { return layouts.get(id); },
    async put(_ns, layout) { layouts.set(layout.id, layout); return layout; },
    async delete(_ns, id) { layouts.delete(id); },
    async importLayouts() {},
  };
  const S = self;
  const values = {
    [S.AppSetting.HIDE_SIGN_IN_PROMPT]: true,
    [S.AppSetting.TELEMETRY_ENABLED]: false,
    [S.AppSetting.CRASH_REPORTING_ENABLED]: false,
    [S.AppSetting.SHOW_OPEN_DIALOG_ON_STARTUP]: false,
    [S.AppSetting.UPDATES_ENABLED]: false,
    [S.AppSetting.LAUNCH_PREFERENCE]: "web",
    [S.AppSetting.TIMEZONE]: "UTC",
  };
  const listeners = new Map();
  const appConfiguration = {
    get: (k) => values[k],
    set: async (k, v) => { values[k] = v; (listeners.get(k) ?? []).forEach((cb) => cb(v)); },
    addChangeListener: (k, cb) => { if (!listeners.has(k)) listeners.set(k, new Set()); listeners.get(k).add(cb); },
    removeChangeListener: (k, cb) => { listeners.get(k)?.delete(cb); },
  };
  await S.initI18n();
  await S.waitForFonts();
  window.__harnessRendered = true;
  ReactDOM.render(
    React.createElement(S.App, {
      deepLinks: [location.href],
      dataSources: [new S.McapLocalDataSourceFactory(), new S.RemoteDataSourceFactory(), new S.FoxgloveWebSocketDataSourceFactory()],
      appConfiguration,
      layoutStorage,
      extensionLoaders: [],
      enableLaunchPreferenceScreen: false,
      enableGlobalCss: true,
    }),
    document.getElementById("root"),
  );
})().catch((err) => { console.error("harness: " + (err && err.stack || err)); window.__harnessError = String(err); });
</script>
</body>
</html>
`;

/**
 * Starts the server on a free loopback port.
 * Returns { url, addFile(absPath) -> http url, setLayout(id, data), close() }.
 */
export async function startServer({ log = () => {} } = {}) {
  const files = new Map(); // "/files/<n>/<basename>" -> abs path
  const layouts = new Map(); // id -> JSON string
  const server = http.createServer((req, res) => {
    handle(req, res).catch((err) => {
      log(`server error on ${req.url}: ${err.message}`);
      if (!res.headersSent) res.writeHead(500);
      res.end();
    });
  });

  async function sendFile(req, res, abs, { ranges }) {
    let st;
    try {
      st = await stat(abs);
    } catch {
      res.writeHead(404);
      res.end();
      return;
    }
    if (!st.isFile()) {
      res.writeHead(404);
      res.end();
      return;
    }
    const type = MIME[path.extname(abs)] ?? "application/octet-stream";
    const headers = { "content-type": type, "cache-control": "no-store" };
    if (ranges) headers["accept-ranges"] = "bytes";
    const range = ranges ? req.headers.range : undefined;
    if (range) {
      const m = /^bytes=(\d*)-(\d*)$/.exec(range.trim());
      let start, end;
      if (m && (m[1] !== "" || m[2] !== "")) {
        if (m[1] === "") {
          start = Math.max(0, st.size - Number(m[2]));
          end = st.size - 1;
        } else {
          start = Number(m[1]);
          end = m[2] === "" ? st.size - 1 : Math.min(Number(m[2]), st.size - 1);
        }
      }
      if (start === undefined || start > end || start >= st.size) {
        res.writeHead(416, { ...headers, "content-range": `bytes */${st.size}` });
        res.end();
        return;
      }
      res.writeHead(206, {
        ...headers,
        "content-range": `bytes ${start}-${end}/${st.size}`,
        "content-length": end - start + 1,
      });
      if (req.method === "HEAD") return res.end();
      createReadStream(abs, { start, end }).pipe(res);
      return;
    }
    res.writeHead(200, { ...headers, "content-length": st.size });
    if (req.method === "HEAD") return res.end();
    createReadStream(abs).pipe(res);
  }

  async function handle(req, res) {
    const url = new URL(req.url, "http://x");
    const p = decodeURIComponent(url.pathname);
    res.setHeader("access-control-allow-origin", "*");
    res.setHeader("access-control-expose-headers", "content-range, content-length, accept-ranges");
    if (req.method === "OPTIONS") {
      res.writeHead(204, {
        "access-control-allow-headers": "range",
        "access-control-allow-methods": "GET, HEAD",
      });
      return res.end();
    }
    if (p === "/" || p === "/index.html") {
      res.writeHead(200, { "content-type": MIME[".html"], "cache-control": "no-store" });
      return res.end(HOST_HTML);
    }
    if (p.startsWith("/layouts/") && p.endsWith(".json")) {
      const id = p.slice("/layouts/".length, -".json".length);
      const body = layouts.get(id);
      if (body === undefined) {
        res.writeHead(404);
        return res.end();
      }
      res.writeHead(200, { "content-type": MIME[".json"], "cache-control": "no-store" });
      return res.end(body);
    }
    if (p.startsWith("/files/")) {
      const abs = files.get(p);
      if (!abs) {
        res.writeHead(404);
        return res.end();
      }
      return sendFile(req, res, abs, { ranges: true });
    }
    for (const [prefix, root] of Object.entries(STATIC_ROOTS)) {
      if (p.startsWith(prefix)) {
        const abs = path.join(root, path.normalize(p.slice(prefix.length)));
        if (!abs.startsWith(root)) break;
        return sendFile(req, res, abs, { ranges: false });
      }
    }
    if (p === "/favicon.ico") {
      res.writeHead(204);
      return res.end();
    }
    log(`server: 404 ${p}`);
    res.writeHead(404);
    res.end();
  }

  await new Promise((resolve, reject) => {
    server.once("error", reject);
    server.listen(0, "127.0.0.1", resolve);
  });
  const { port } = server.address();
  const base = `http://127.0.0.1:${port}`;
  return {
    url: base,
    addFile(abs) {
      const key = `/files/${files.size}/${path.basename(abs)}`;
      files.set(key, abs);
      return base + key.split("/").map(encodeURIComponent).join("/");
    },
    setLayout(id, data) {
      layouts.set(id, JSON.stringify(data));
    },
    close() {
      server.closeAllConnections?.();
      return new Promise((r) => server.close(() => r()));
    },
  };
}
