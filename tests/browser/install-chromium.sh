#!/usr/bin/env bash
# Install Debian's chromium for the browser test (tests/browser). Called by .ci/run.
# Skips politely (exit 0) when chromium is already there or apt is not usable here; the test
# then skips itself when no chromium is on PATH.
set -euo pipefail

if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
    echo "install-chromium: $(command -v chromium || command -v chromium-browser) already installed"
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "install-chromium: no apt-get here; skipping (the browser test will skip)"
    exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
        SUDO="sudo -n"
    else
        echo "install-chromium: not root and no password-less sudo; skipping"
        exit 0
    fi
fi
export DEBIAN_FRONTEND=noninteractive
if ! $SUDO apt-get update -q >/dev/null || ! $SUDO apt-get install -y -q --no-install-recommends chromium >/dev/null; then
    echo "install-chromium: apt-get failed; skipping (the browser test will skip)"
    exit 0
fi
echo "install-chromium: installed $(command -v chromium)"
