#!/usr/bin/env bash
# Installs what shoal needs on a Debian machine (as root or with sudo). Idempotent: a second run
# installs nothing. Used by scripts/run.sh and scripts/test.sh.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

APT_PACKAGES=(
  liblcm-dev liblcm-bin liblcm-java   # liblcm 1.3.1, lcm-gen, lcm-logger, lcm-logplayer, lcm.jar
  libglib2.0-dev                      # pkg-config lcm
  libclang-dev                        # bindgen
  libjchart2d-java                    # lcm-spy's charts
  default-jdk-headless                # javac for the lcm-spy types jar
  python3-venv                        # the interop venv
  iproute2 util-linux                 # ip, unshare: private network namespaces for udpm tests
  pkg-config gcc
  fonts-dejavu-core                   # text in the mission plot's PNG
)

sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi

missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# Debian's default-jdk-headless is satisfied by any installed javac.
if command -v javac >/dev/null 2>&1; then
  missing=("${missing[@]/default-jdk-headless}")
fi
missing=($(printf '%s\n' "${missing[@]}" | grep -v '^$' || true))
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  "${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  "${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo not found; install Rust (rustup) first" >&2
  exit 1
fi

# Python venv with the PyPI lcm package (interop peer for tests).
venv="$root/.venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c "import lcm" >/dev/null 2>&1; then
  "$venv/bin/pip" install -q --disable-pip-version-check "lcm>=1.5,<1.6"
fi
