#!/usr/bin/env bash
# Opens DIR/index.html (written by deapfit --plot DIR) in headless Chromium, checks that every
# <img> of the page loaded (a copy of the page with a small script that counts the images with
# a natural width, read back with --dump-dom), and takes a screenshot.
# Usage: tools/plot_screenshot.sh DIR [OUT.png] [WIDTHxHEIGHT]   (default DIR/screenshot.png,
# 1100x4200). Needs chromium (tools/setup.sh --browser). Exit 0 when every figure loaded.
set -euo pipefail
dir=$(cd "${1:?usage: plot_screenshot.sh DIR [OUT.png] [WxH]}" && pwd)
out=${2:-$dir/screenshot.png}
size=${3:-1100,4200}
size=${size/x/,}
browser=$(command -v chromium || command -v chromium-browser || command -v google-chrome || true)
[[ -n $browser ]] || { echo "plot_screenshot: no chromium found (tools/setup.sh --browser)" >&2; exit 2; }
[[ -f $dir/index.html ]] || { echo "plot_screenshot: $dir/index.html not found" >&2; exit 2; }
flags=(--headless --no-sandbox --disable-gpu --hide-scrollbars --allow-file-access-from-files)
check=$dir/.plot_screenshot_check.html
profile=$(mktemp -d)
trap 'rm -f "$check"; rm -rf "$profile"' EXIT
script='<script>window.addEventListener("load",function(){var i=document.images,n=0;
for(var k=0;k<i.length;k++)if(i[k].complete)if(i[k].naturalWidth>0)n++;
document.body.setAttribute("data-loaded",n+"/"+i.length);});</script>'
sed "s#</body>#${script//$'\n'/}</body>#" "$dir/index.html" >"$check"
dom=$("$browser" "${flags[@]}" --user-data-dir="$profile" --virtual-time-budget=5000 --dump-dom \
      "file://$check" 2>/dev/null)
loaded=$(grep -o 'data-loaded="[0-9]*/[0-9]*"' <<<"$dom" | head -1 | tr -dc '0-9/')
"$browser" "${flags[@]}" --user-data-dir="$profile" --window-size="$size" --screenshot="$out" \
  "file://$dir/index.html" >/dev/null 2>&1
[[ -s $out ]] || { echo "plot_screenshot: no screenshot written" >&2; exit 1; }
echo "plot_screenshot: $out; images loaded: ${loaded:-unknown}"
[[ -n $loaded && ${loaded%/*} == "${loaded#*/}" && ${loaded%/*} -gt 0 ]]
