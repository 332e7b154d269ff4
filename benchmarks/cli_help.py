"""Benchmark: wall time of ``whirl --help`` (target: under 0.5 s) and of one command's help, as a user
starts them (a new process each), against two baselines measured in the same run: a bare Python start
(the floor) and importing every command module (what ``whirl --help`` did before its imports were lazy).
Prints one JSON object (medians over ``--repeat`` runs, in seconds).

    python benchmarks/cli_help.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

ALL_COMMANDS = ("import importlib; from whirlrig.rig.cli import COMMANDS; "
                "[importlib.import_module('whirlrig.rig.commands.' + m) for m, _ in COMMANDS.values()]")


def wall(cmd: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    py = sys.executable
    whirl = [py, "-c", "import sys; from whirlrig.rig.cli import main; sys.exit(main())"]
    out = {
        "python_start_s": wall([py, "-c", "pass"], args.repeat),
        "whirl_help_s": wall(whirl + ["--help"], args.repeat),
        "whirl_sweep_help_s": wall(whirl + ["sweep", "--help"], args.repeat),
        "import_every_command_s": wall([py, "-c", ALL_COMMANDS], args.repeat),
        "target_whirl_help_s": 0.5, "repeat": args.repeat, "cpu_count": os.cpu_count(),
    }
    script = os.path.join(os.path.dirname(sys.executable), "whirl")
    if os.path.exists(script):           # the installed console script, as a user types it
        out["whirl_console_script_help_s"] = wall([script, "--help"], args.repeat)
    out["help_over_python_start"] = out["whirl_help_s"] / out["python_start_s"]
    out["eager_imports_over_help"] = out["import_every_command_s"] / out["whirl_help_s"]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
