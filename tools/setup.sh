#!/usr/bin/env bash
# Installs the Debian packages deapfit builds, tests and benchmarks with, when they are missing.
# Idempotent: a machine that has them all is left alone (no apt-get call at all).
set -euo pipefail
pkgs=(build-essential cmake pkg-config
      libceres-dev libeigen3-dev libgsl-dev libcsv-dev libjansson-dev libssl-dev libcmocka-dev
      calculix-ccx libplplot-dev plplot-driver-cairo locales)
# locales: a locale with a decimal comma (de_DE.UTF-8, generated below), without which
# test_record's test_locale_independent can only skip;
# calculix-ccx: test_export_ccx runs the exported Abaqus card in CalculiX; libplplot-dev and
# plplot-driver-cairo: the figures of --plot DIR (PNG and SVG through the cairo driver).
# optional: --bench (the scipy/pandas baselines), --format (clang-format, for .clang-format),
# --fuzz (clang with libFuzzer, for tools/fuzz.sh), --browser (headless Chromium for
# tools/plot_screenshot.sh); none is needed by the build itself.
for opt in "$@"; do
  case "$opt" in
    --bench) pkgs+=(python3-scipy python3-numpy python3-pandas) ;;
    --format) pkgs+=(clang-format) ;;
    --fuzz) pkgs+=(clang) ;;
    --browser) pkgs+=(chromium) ;;
  esac
done
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi
# the decimal-comma locale (localedef from the locales package's sources), once
if ! locale -a 2>/dev/null | grep -qi '^de_DE\.utf-\?8$'; then
  echo "setup: generating the locale de_DE.UTF-8" >&2
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  $SUDO localedef -i de_DE -f UTF-8 de_DE.UTF-8
fi
