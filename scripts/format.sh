#!/usr/bin/env bash
# Formats the C++ sources with the project's .clang-format, or with --check lists those that are
# not formatted (with the first lines of the change) and exits 1. Files: every tracked .cpp and .h.
# Exits 77 (a skip to ctest) when no clang-format is installed (scripts/setup.sh installs it).
set -euo pipefail
cd "$(dirname "$0")/.."
tool=""
for t in clang-format-14 clang-format; do
  if command -v "$t" >/dev/null; then tool="$t"; break; fi
done
if [ -z "$tool" ]; then
  echo "format: no clang-format installed (scripts/setup.sh installs it); skipped" >&2
  exit 77
fi
mapfile -t files < <(git ls-files '*.cpp' '*.h')
if [ "${1:-}" != "--check" ]; then
  "$tool" --style=file -i "${files[@]}"
  exit 0
fi
bad=0
for f in "${files[@]}"; do
  if ! "$tool" --style=file "$f" | cmp -s - "$f"; then
    echo "format: $f is not formatted (scripts/format.sh formats it):" >&2
    "$tool" --style=file "$f" | diff -u "$f" - | sed -n '3,12p' >&2 || true
    bad=1
  fi
done
[ "$bad" -eq 0 ] && echo "format: ${#files[@]} files formatted as .clang-format says"
exit "$bad"
