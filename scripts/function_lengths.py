#!/usr/bin/env python3
"""Lists the functions longer than a limit (default 60 lines) in the project's sources.

House rule (docs/architecture.md, "Code"): no function over 60 lines outside the SIMD packet
kernels (src/render/integrate/packets/), whose lockstep loops are kept whole for the compiler.
A function is counted from the line its signature starts on (at column 0, or 2 inside a class,
as the house style puts it, wrapped or not) to the brace that closes it at that indentation. Exits 1 when any
function outside the exempt folders is longer than the limit, listing each as
"<lines> <file>:<line> <name>"; 0 otherwise.

Usage: scripts/function_lengths.py [--limit N] [--all] [ROOT ...]
"""
import argparse
import os
import re
import sys

EXEMPT = ("src/render/integrate/packets/",)
CONTROL = re.compile(r"^\s*(if|for|while|switch|namespace|struct|class|union|enum|else|do|catch|try|extern)\b")


def functions(path):
    """Yields (lines, first line, name) for each function body in the file."""
    lines = open(path, encoding="utf-8", errors="replace").read().split("\n")
    i = 0
    while i < len(lines):
        start = signature_start(lines, i)
        if start is not None:
            indent = re.match(r"^( *)", lines[start]).group(1)
            close = re.compile("^" + indent + r"\}")
            j = i + 1
            while j < len(lines) and not close.match(lines[j]):
                j += 1
            name = re.search(r"([\w:~<>]+)\s*\(", " ".join(lines[start:i + 1]))
            yield j - start + 1, start + 1, name.group(1) if name else "?"
            i = j
        i += 1


def signature_start(lines, i):
    """The line a function's signature starts on when line i opens its body, else None."""
    if not re.search(r"\{\s*$", lines[i]) or re.search(r"[=;]\s*\{\s*$|^\s*\{", lines[i]):
        return None
    k = i
    while k >= 0 and len(lines[k]) - len(lines[k].lstrip(" ")) > 2:
        k -= 1
        if k < 0 or re.search(r"[;{}]\s*$|^\s*(//|#)", lines[k]) or not lines[k].strip():
            return None
    head = lines[k]
    if k < 0 or not head.strip() or head.lstrip().startswith(("//", "#", "}")) or CONTROL.match(head):
        return None
    text = " ".join(lines[k:i + 1])
    if "(" not in text or not re.search(r"\)\s*(const\s*)?(noexcept\s*)?(override\s*)?(->[^{]*)?(:[^{]*)?\{\s*$", text):
        return None
    return k


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--limit", type=int, default=60)
    parser.add_argument("--all", action="store_true", help="also list the exempt folders' functions")
    parser.add_argument("roots", nargs="*", default=["src", "apps", "python/src", "include"])
    args = parser.parse_args()
    top = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    found = []
    for root in args.roots:
        for folder, _, names in os.walk(os.path.join(top, root)):
            for name in sorted(names):
                if not name.endswith((".cpp", ".h")):
                    continue
                path = os.path.join(folder, name)
                rel = os.path.relpath(path, top)
                exempt = rel.startswith(EXEMPT)
                if exempt and not args.all:
                    continue
                for length, line, function in functions(path):
                    if length > args.limit:
                        found.append((length, rel, line, function, exempt))
    for length, rel, line, function, exempt in sorted(found, reverse=True):
        print(f"{length} {rel}:{line} {function}{' (exempt)' if exempt else ''}")
    failing = [f for f in found if not f[4]]
    if failing:
        print(f"{len(failing)} function(s) over {args.limit} lines", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
