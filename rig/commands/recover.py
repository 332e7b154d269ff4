"""``whirl recover FILE [-o OUT]``: rewrite an unfinished (crashed) MCAP recording, complete and indexed."""

from __future__ import annotations

import json
from pathlib import Path

from ..recording import recover
from ._paths import input_file, output_file


def configure(p):
    p.description = ("Read every complete chunk of an MCAP recording that was never finished (the recording "
                     "process was killed or the computer lost power) and write it again as a complete, "
                     "indexed file that every MCAP tool (and Foxglove) opens. A finished file is copied as it is.")
    p.add_argument("file", metavar="FILE.mcap", help="the recording to recover")
    p.add_argument("-o", "--output", metavar="OUT.mcap", help="output file (default FILE.recovered.mcap)")
    p.add_argument("--json", action="store_true", help="print the recovery report as JSON")


def run(args) -> int:
    src = Path(args.file)
    out = Path(args.output) if args.output else src.with_name(src.stem + ".recovered.mcap")
    input_file(src, "recording")
    output_file(out, "-o")
    rep = recover(src, out)
    if args.json:
        print(json.dumps(rep.to_json() | {"output": str(out)}))
        return 0
    state = "complete" if rep.complete else "unfinished"
    print(f"{src}: {state}; {rep.messages} messages in {rep.chunks} chunks recovered"
          + (f", {rep.bad_chunks} damaged chunks skipped" if rep.bad_chunks else "")
          + (f", {rep.truncated_bytes} trailing bytes of an incomplete record dropped" if rep.truncated_bytes else ""))
    for p in rep.problems:
        print(f"  note: {p}")
    print(f"written {out}")
    return 0
