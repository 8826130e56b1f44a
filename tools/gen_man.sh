#!/usr/bin/env bash
# Writes the deapfit(1) man page from the program's own help texts (deapfit --help and
# deapfit help COMMAND for every command of deapfit help --list), so the page and --help cannot
# disagree. Usage: tools/gen_man.sh PATH/TO/deapfit OUT.1 (run by the build: target deapfit_man).
set -euo pipefail
bin=$1
out=$2
version=$("$bin" --version | awk '{print $2}')
# roff: escape backslashes, protect lines that start with '.' or "'", keep the layout (.nf).
esc() { sed -e 's/\\/\\e/g' -e "s/^\([.']\)/\\\\\&\1/"; }
{
  printf '.TH DEAPFIT 1 "" "deapfit %s" "User Commands"\n' "$version"
  printf '.SH NAME\ndeapfit \\- Yeoh + Prony parameters of dielectric elastomer films, and the energy of a generator made of them\n'
  printf '.SH SYNOPSIS\n.nf\n'
  "$bin" --help | esc
  printf '.fi\n'
  for cmd in $("$bin" help --list); do
    printf '.SH COMMAND: %s\n.nf\n' "$(echo "$cmd" | tr '[:lower:]' '[:upper:]')"
    "$bin" help "$cmd" | esc
    printf '.fi\n'
  done
  printf '.SH SEE ALSO\nThe equations: share/doc/deapfit/model.md; the simulator: share/doc/deapfit/simulator.md.\n'
} >"$out.tmp"
mv "$out.tmp" "$out"
