#!/usr/bin/env bash
# Install Debian's Chromium and ChromeDriver for the dashboard's browser tests (tests/suite/serve.rs),
# as scripts/slurm-up.sh installs Slurm for the batch tests. Needs root and apt-get; does
# nothing when both are already there. Prints the two paths, browser first.
set -euo pipefail

say() { printf 'browser-up: %s\n' "$*" >&2; }

if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
    [[ $(id -u) -eq 0 ]] || { say "ERROR: chromium/chromedriver missing and not root to install them"; exit 1; }
    say "installing chromium chromium-driver"
    # --no-install-recommends keeps out the fonts, the sandbox helper and the desktop extras.
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        chromium chromium-driver >&2 \
        || { apt-get update >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y \
            --no-install-recommends chromium chromium-driver >&2; }
fi
command -v chromium
command -v chromedriver
