"""Regenerate the register table in docs/myocontrol.md from the RegisterMap.

    python -m cores.myocontrol.gendoc [--check]

The table between the ``<!-- regmap:begin -->`` / ``<!-- regmap:end -->`` markers is
``regmap(buses=1, boards_per_bus=1).markdown()``; per-motor and per-bus registers repeat
with the index (``ctrl0``, ``ctrl1``...).
"""
import argparse
import os
import sys

from .regs import regmap

DOC = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "myocontrol.md")
BEGIN, END = "<!-- regmap:begin -->", "<!-- regmap:end -->"


def render(text):
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + BEGIN + "\n" + regmap(1, 1).markdown() + END + tail


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--check", action="store_true", help="exit 1 if the doc is out of date")
    args = ap.parse_args(argv)
    text = open(DOC).read()
    new = render(text)
    if args.check:
        sys.exit(0 if new == text else 1)
    open(DOC, "w").write(new)


if __name__ == "__main__":
    main()
