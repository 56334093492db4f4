#!/usr/bin/env bash
# setup.sh: installs what tests/foxglove needs, idempotently, on a Debian machine.
#   1. Debian's chromium (/usr/bin/chromium), if missing;
#   2. node_modules from package-lock.json (npm ci), if missing or older than the lock file
#      (Debian's nodejs and npm first, if there is no node).
# Needs only the Debian mirrors and the npm registry. Run as root, or as a user with sudo.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
fail() { echo "setup.sh: FAILED: $*" >&2; exit 1; }

if [ "$(id -u)" -eq 0 ]; then SUDO=(); else
  command -v sudo >/dev/null 2>&1 || fail "not root and sudo is missing; run as root"
  SUDO=(sudo -n)
fi

# 1. chromium
if [ -x /usr/bin/chromium ]; then
  echo "chromium: present ($(/usr/bin/chromium --version 2>/dev/null | head -1))"
else
  apt_update() {
    echo "chromium: apt-get update"
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq >/tmp/fleet-foxglove-apt-update.log 2>&1 \
      || fail "apt-get update failed (see /tmp/fleet-foxglove-apt-update.log)"
  }
  apt_install() {
    echo "chromium: apt-get install -y chromium"
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium \
      >/tmp/fleet-foxglove-apt-install.log 2>&1
  }
  # update only if apt does not know a candidate for chromium (fresh machine, empty lists)
  policy="$(apt-cache policy chromium 2>/dev/null || true)"
  case "$policy" in *"Candidate: "[0-9]*) ;; *) apt_update; updated=1 ;; esac
  if ! apt_install; then
    # stale package lists give 404s: update once and retry
    [ -n "${updated:-}" ] && fail "apt-get install chromium failed (see /tmp/fleet-foxglove-apt-install.log)"
    apt_update
    apt_install || fail "apt-get install chromium failed (see /tmp/fleet-foxglove-apt-install.log)"
  fi
  [ -x /usr/bin/chromium ] || fail "chromium installed but /usr/bin/chromium is missing"
  echo "chromium: installed ($(/usr/bin/chromium --version 2>/dev/null | head -1))"
fi

# 2. node_modules (Debian's nodejs and npm first, if the machine has no node)
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  echo "node: apt-get install -y nodejs npm"
  "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm >/tmp/fleet-foxglove-apt-node.log 2>&1 \
    || { "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null 2>&1 &&
         "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm >/tmp/fleet-foxglove-apt-node.log 2>&1; } \
    || fail "apt-get install nodejs npm failed (see /tmp/fleet-foxglove-apt-node.log)"
fi
node -e 'process.exit(+process.versions.node.split(".")[0] >= 18 ? 0 : 1)' \
  || fail "node $(node --version) is too old (need Node.js >= 18)"
cd "$here"
stamp="node_modules/.package-lock.json"   # npm writes this on every install
if [ -d node_modules ] && [ -f "$stamp" ] && [ ! "$stamp" -ot package-lock.json ]; then
  echo "npm: node_modules up to date"
else
  echo "npm: npm ci (node $(node --version), npm $(npm --version))"
  npm ci --no-audit --no-fund --loglevel=error >/tmp/fleet-foxglove-npm-ci.log 2>&1 \
    || { tail -20 /tmp/fleet-foxglove-npm-ci.log >&2; fail "npm ci failed (see /tmp/fleet-foxglove-npm-ci.log)"; }
  echo "npm: installed $(ls node_modules | wc -l) top-level packages"
fi
[ -f node_modules/@foxglove/studio-base/assets/index.js ] || fail "node_modules/@foxglove/studio-base/assets/index.js missing"
echo "setup.sh: ok"
