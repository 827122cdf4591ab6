#!/usr/bin/env bash
# Install Debian's chromium for the viewer's end-to-end browser test (tests/test_viewer_browser.py), if missing.
# Idempotent: does nothing when a chromium is already on PATH. Needs root (CI runs as root) or sudo.
set -euo pipefail

if command -v chromium >/dev/null 2>&1; then
    echo "install_browser: $(chromium --version 2>/dev/null || echo chromium) already installed"
    exit 0
fi

as_root=()
if [ "$(id -u)" -ne 0 ]; then
    as_root=(sudo)
fi

export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -qq
"${as_root[@]}" apt-get install -y -qq chromium >/dev/null
echo "install_browser: installed $(chromium --version 2>/dev/null || echo chromium)"
