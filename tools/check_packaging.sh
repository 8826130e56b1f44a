#!/usr/bin/env bash
# The packaging contract: the umbrella header deapfit/deapfit.h includes every public header, and
# every function declared in the public headers (include/deapfit/*.h) is exported by the library,
# so an embedder that links it finds each one; a static archive is position-independent (it links
# whole into a plugin .so). A shared library is read
# with `nm -D` (its dynamic symbols); a static archive with `readelf -s` (the objects' symbol
# visibility: a declaration without DEAP_API is compiled hidden, and a shared build would then
# leave it out). Usage: check_packaging.sh INCLUDE_DIR LIBRARY. Exit 0, or 1 listing what is missing.
set -euo pipefail
inc=$1
lib=$2
# top-level declarations "[DEAP_API] type [*]deap_name(" (not typedefs, not static inline helpers)
status=0
for h in "$inc"/deapfit/*.h; do
  name=$(basename "$h")
  [[ $name == deapfit.h || $name == export.h ]] && continue # export.h: included by every header
  if ! grep -q "^#include \"deapfit/$name\"" "$inc/deapfit/deapfit.h"; then
    echo "check_packaging: the umbrella header deapfit.h does not include deapfit/$name" >&2
    status=1
  fi
done
decl='^(DEAP_API[[:space:]]+)?(const[[:space:]]+)?(unsigned[[:space:]]+|struct[[:space:]]+)?[A-Za-z_][A-Za-z0-9_]*[[:space:]*]+deap_[a-z0-9_]+\('
declared=$(grep -hE "$decl" "$inc"/deapfit/*.h | sed -E 's/.*[[:space:]*](deap_[a-z0-9_]+)\(.*/\1/' | sort -u)
case "$lib" in
  *.so | *.so.*) exported=$(nm -D --defined-only "$lib" | awk '$2 == "T" {print $3}' | sort -u) ;;
  *.a) exported=$(readelf -sW "$lib" | awk '$4 == "FUNC" && $5 == "GLOBAL" && $6 == "DEFAULT" &&
                                            $7 != "UND" {print $8}' | sort -u) ;;
  *) echo "check_packaging: $lib is neither a shared library nor a static archive" >&2; exit 2 ;;
esac
n=$(wc -l <<<"$declared")
if ((n < 100)); then
  echo "check_packaging: only $n declarations found in $inc/deapfit: the pattern no longer matches" >&2
  exit 1
fi
missing=$(comm -23 <(echo "$declared") <(echo "$exported"))
if [[ -n $missing ]]; then
  echo "check_packaging: declared in $inc/deapfit but not exported by $(basename "$lib")" \
       "(a declaration without DEAP_API?):" >&2
  echo "$missing" | sed 's/^/  /' >&2
  exit 1
fi
if [[ $lib == *.a ]]; then
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  if ! "${CC:-cc}" -shared -o "$tmp/plugin.so" -Wl,--whole-archive "$lib" -Wl,--no-whole-archive \
       2>"$tmp/log"; then
    echo "check_packaging: $(basename "$lib") does not link into a shared object (not -fPIC):" >&2
    head -5 "$tmp/log" >&2
    status=1
  fi
fi
((status == 0)) || exit 1
echo "check_packaging: all $n declared functions exported by $(basename "$lib")${tmp:+; it links into a shared object}"
