#!/usr/bin/env bash
# Every relative link in the repository's Markdown pages ([text](target) and ![alt](target))
# must name a file or folder that exists inside the repository. Web links and in-page anchors
# are not checked. Usage: docs_links_test.sh REPOSITORY_ROOT
set -euo pipefail
root="$(cd "${1:?usage: docs_links_test.sh REPOSITORY_ROOT}" && pwd -P)"
failures=0
checked=0
while IFS= read -r -d '' page; do
  dir="$(dirname "$page")"
  # One target per line: the text between "](" and the next ")" (targets hold no spaces here).
  while IFS= read -r target; do
    case "$target" in
      http://* | https://* | mailto:* | '#'*) continue ;;
    esac
    path="${target%%#*}"
    [ -n "$path" ] || continue
    checked=$((checked + 1))
    resolved="$(realpath -m "$dir/$path")"
    case "$resolved" in
      "$root" | "$root"/*) ;;
      *) echo "${page#"$root"/}: link '$target' points outside the repository"; failures=$((failures + 1)); continue ;;
    esac
    if [ ! -e "$resolved" ]; then
      echo "${page#"$root"/}: link '$target' does not resolve"
      failures=$((failures + 1))
    fi
  done < <(grep -o '](\([^)]*\))' "$page" | sed 's/^](\(.*\))$/\1/')
done < <(find "$root" -name '*.md' -not -path '*/build*' -not -path '*/.git/*' -not -path '*/out/*' -print0)
echo "docs links: $checked checked, $failures broken"
[ "$failures" -eq 0 ]
