"""Fuzz (issue 9, "Done when"): generated rig, plan, ``--set`` and CSV inputs never end in a traceback
or a hang; every refusal is one line and exit code 2.

In process, through ``whirlrig.rig.cli.main`` with a hypothesis deadline per example (320 examples):

* rig files: the packaged rig with 1-3 keys replaced by generated values or removed, or unknown keys
  added, then ``whirl rig show FILE --json`` (validation, then the derived figures);
* plans: the demonstrator plan mutated the same way, then ``whirl run PLAN --backend hardware``,
  which validates the plan and then refuses the simulated devices before opening any;
* ``--set KEY=VALUE`` texts on the rig and the plan, and raw YAML text and bytes as a rig file;
* CSV files as ``whirl identify FILE`` and as the rig's blade geometry table.

Out of process (a process with a timeout each, 24 cases): device files and FIFOs as rig, plan, CSV
and recording, 20,000-deep nesting, 400-digit integers, binary and UTF-16 files, wrong units,
unwritable output paths, simulated devices for ``--backend hardware``.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from datetime import timedelta

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from whirlrig.base.config import config_path, load_yaml
from whirlrig.procedures.plan import plan_path
from whirlrig.rig.cli import main

FUZZ = dict(deadline=timedelta(seconds=3), derandomize=True, database=None,
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

RIG = load_yaml(config_path("flexible_pylon"))
PLAN = load_yaml(plan_path("demonstrator"))

SPECIAL = [10**400, -(10**400), 1e-308, 5e-324, 1e308, -1e308, 135, 209.4, 2.8, 0, -1, 0.0, -0.0, 2**63, 2**64 + 1,
           "", " ", "nan", ".inf", "1e400", "../../../x", "/dev/zero", "sim://", "serial://", "\x1b[2J", "é",
           "\u202e", "0x10", "1_000", "~", "null", "yes"]
SPECIAL_TEXT = ["1" + "0" * 400, "1e-308", "135", "209.4", "2.8", ".nan", "-.inf", "[1, 2", "{a: 1}", "[[[[[[[[",
                "'unterminated", '"\\x00"', "&a [*a]", "*undefined", "!!python/object:os.system", "!!binary AAAA",
                "2001-12-14", "[" * 200 + "]" * 200, "- a\n- b", "a: b: c", "|\n  text", "0o777", "0b101", "+.5"]


def paths_of(d, prefix=()):
    """Every key path (tuples of dict keys and list indices) of a parsed YAML tree."""
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for k, v in items:
        yield prefix + (k,)
        yield from paths_of(v, prefix + (k,))


RIG_PATHS = list(paths_of(RIG))
PLAN_PATHS = list(paths_of(PLAN))
RIG_KEYS = sorted({".".join(map(str, p)) for p in RIG_PATHS if all(isinstance(k, str) for k in p)})
PLAN_KEYS = sorted({".".join(map(str, p)) for p in PLAN_PATHS if all(isinstance(k, str) for k in p)})

scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**420), max_value=10**420),
    st.sampled_from(SPECIAL), st.booleans(), st.none(), st.text(max_size=20),
)
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(st.text(max_size=8), inner, max_size=3), max_leaves=8)


@st.composite
def mutated(draw, base, paths):
    """``base`` with 1-3 keys replaced, removed or added."""
    d = yaml.safe_load(yaml.safe_dump(base))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths))
        node = d
        for k in path[:-1]:
            node = node[k] if isinstance(node, (dict, list)) and (isinstance(node, dict) and k in node
                                                                  or isinstance(node, list) and k < len(node)) else None
            if node is None:
                break
        if not isinstance(node, (dict, list)):
            continue
        last = path[-1]
        if isinstance(node, dict) and last not in node:
            continue
        if isinstance(node, list) and not (isinstance(last, int) and last < len(node)):
            continue
        action = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add"]))
        if action == "delete" and isinstance(node, dict):
            del node[last]
        elif action == "add" and isinstance(node, dict):
            node[draw(st.text(min_size=1, max_size=12))] = draw(values)
        else:
            node[last] = draw(values)
    return d


def cli(argv) -> tuple[int, str]:
    """Run ``whirl ARGV`` in process: (exit code, stderr). An uncaught exception fails the test."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:          # argparse: a usage error, exit 2
            code = e.code
    return code, err.getvalue()


def assert_clean(code, err, allowed=(0, 2)):
    assert code in allowed, (code, err)
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    if code == 2 and lines and not lines[0].startswith("usage:"):
        assert len(lines) == 1 and lines[0].startswith("whirl ") and len(lines[0]) < 1500, err


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    for argv in (["rig", "show", "flexible_pylon", "--json"], ["identify", str(d / "none.csv")],
                 ["run", "demonstrator", "--rig", "flexible_pylon", "--backend", "hardware"]):
        cli(argv)                        # imports before the deadline applies
    return d


def write_yaml(path, data) -> str:
    path.write_text(yaml.safe_dump(data, allow_unicode=False), encoding="utf-8")
    return str(path)


@settings(max_examples=90, **FUZZ)
@given(data=mutated(RIG, RIG_PATHS))
def test_fuzz_rig_files(work, data):
    assert_clean(*cli(["rig", "show", write_yaml(work / "rig.yaml", data), "--json"]))


@settings(max_examples=70, **FUZZ)
@given(data=mutated(PLAN, PLAN_PATHS))
def test_fuzz_plan_files(work, data):
    f = write_yaml(work / "plan.yaml", data)
    code, err = cli(["run", f, "--rig", "flexible_pylon", "--backend", "hardware", "--no-viewer"])
    assert_clean(code, err, allowed=(2,))       # a valid plan is refused afterwards: sim:// devices


set_values = st.one_of(st.sampled_from(SPECIAL_TEXT), st.text(max_size=40),
                       st.floats(allow_nan=True, allow_infinity=True).map(repr),
                       st.integers(min_value=-(10**450), max_value=10**450).map(str))


@settings(max_examples=90, **FUZZ)
@given(target=st.sampled_from(["rig", "rig", "plan"]), key=st.data(), value=set_values)
def test_fuzz_set_overrides(work, target, key, value):
    keys = RIG_KEYS if target == "rig" else PLAN_KEYS
    k = key.draw(st.one_of(st.sampled_from(keys), st.text(max_size=20)))
    if target == "rig":
        code, err = cli(["rig", "show", "flexible_pylon", f"--set={k}={value}", "--json"])
        assert_clean(code, err)
    else:
        code, err = cli(["run", "demonstrator", "--rig", "flexible_pylon", "--backend", "hardware",
                         f"--set=plan.{k}={value}"])
        assert_clean(code, err, allowed=(2,))


YAML_CHARS = ":-[]{}\n #&*!|>'\"0123456789.eE+-_abcnul\t%@`,?"


@settings(max_examples=30, **FUZZ)
@given(content=st.one_of(st.text(alphabet=YAML_CHARS, max_size=300).map(lambda t: t.encode("utf-8")),
                         st.binary(max_size=300),
                         st.text(max_size=100).map(lambda t: t.encode("utf-16"))))
def test_fuzz_yaml_text_and_bytes(work, content):
    f = work / "raw.yaml"
    f.write_bytes(content)
    assert_clean(*cli(["rig", "show", str(f)]))


cells = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers().map(str),
                  st.sampled_from(["", " ", "x", "1e400", "nan", "#", '"', "1,2"]), st.text(max_size=6))
HEADERS = ["time_s", "pitch", "yaw", "r_m", "chord_m", "thickness_m", "r", "chord", "", "#c"]


@st.composite
def csv_text(draw):
    if draw(st.integers(0, 5)) == 0:
        return draw(st.binary(max_size=200))
    header = draw(st.lists(st.sampled_from(HEADERS) | st.text(max_size=6), min_size=0, max_size=5))
    rows = draw(st.lists(st.lists(cells, max_size=6), max_size=20))
    sep = draw(st.sampled_from([",", ";", "\t", ", "]))
    lines = [sep.join(header)] + [sep.join(r) for r in rows]
    return "\n".join(lines).encode("utf-8", "surrogatepass")


@settings(max_examples=40, **FUZZ)
@given(content=csv_text())
def test_fuzz_csv_files(work, content):
    f = work / "signal.csv"
    f.write_bytes(content)
    assert_clean(*cli(["identify", str(f), "--json"]))
    assert_clean(*cli(["rig", "show", "flexible_pylon", f"--set=propeller.blade.geometry_file={f}"]))


# ------------------------------------------------------------------------------------------------
# out of process: what could hang or crash the interpreter is run under a timeout


def _subprocess_cases(d) -> list[list[str]]:
    fifo_yaml, fifo_csv, fifo_mcap = d / "fifo.yaml", d / "fifo.csv", d / "fifo.mcap"
    for f in (fifo_yaml, fifo_csv, fifo_mcap):
        os.mkfifo(f)
    utf16 = d / "utf16.yaml"
    utf16.write_bytes(config_path("flexible_pylon").read_text().encode("utf-16"))
    binary = d / "binary.yaml"
    binary.write_bytes(bytes(range(256)) * 8)
    deep = d / "deep.yaml"
    deep.write_text("name: " + "[" * 20000 + "]" * 20000 + "\n")
    passwd = d / "passwd"
    passwd.write_text("".join(f"user{i}:x:{i}:{i}::/home/user{i}:/bin/sh\n" for i in range(300)))
    junk = d / "junk.mcap"
    junk.write_bytes(b"x" * 100)
    return [
        ["rig", "show", "/dev/zero"], ["predict", "/dev/zero"], ["run", "/dev/zero", "--rig", "flexible_pylon"],
        ["identify", "/dev/zero"], ["analyze", "/dev/zero"], ["recover", "/dev/zero"],
        ["rig", "show", str(fifo_yaml)], ["run", str(fifo_yaml), "--rig", "flexible_pylon"],
        ["identify", str(fifo_csv)], ["analyze", str(fifo_mcap)], ["calibrate", str(fifo_mcap), "--rig",
                                                                   "flexible_pylon", "-o", str(d / "c.yaml")],
        ["rig", "show", "flexible_pylon", f"--set=propeller.blade.geometry_file={fifo_csv}"],
        ["rig", "show", str(utf16)], ["rig", "show", str(binary)], ["rig", "show", str(deep)],
        ["rig", "show", "flexible_pylon", "--set=pylon.length_m=" + "[" * 20000],
        ["rig", "show", "flexible_pylon", "--set=pylon.length_m=1" + "0" * 400],
        ["rig", "show", "flexible_pylon", "--set=pylon.length_m=1e-308"],
        ["rig", "show", "flexible_pylon", "--set=pylon.length_m=135"],
        ["predict", str(passwd)],
        ["predict", "flexible_pylon", "--plot", "/proc/whirl-fuzz/p"],
        ["analyze", str(junk), "--report", "/proc/whirl-fuzz/x"],
        ["devices", "flexible_pylon", "--backend", "hardware"],
        ["run", "demonstrator", "--rig", "flexible_pylon", "--set", "plan.name=../../../x"],
    ]


#: One process per case, each forked (with its own 60 s timeout) from a server process that imported the CLI and its
#: command modules once: as 24 fresh interpreters, the cases spent most of their 13-15 s of CPU importing numpy,
#: scipy and the package. A case's process is still its own: stdin /dev/null, the working directory, its stderr,
#: ``sys.argv`` as ``python -m whirlrig.rig.cli ARGV`` sets it, the exit code of ``sys.exit(main())``, a traceback if
#: an exception escapes, a kill after the timeout (a hang). The server is a clean interpreter, not a fork of pytest.
FORK_SERVER = r"""
import importlib, json, os, signal, sys, time, traceback
import whirlrig.rig.cli as cli
for module, _ in cli.COMMANDS.values():
    importlib.import_module("whirlrig.rig.commands." + module)

cases = json.load(sys.stdin)
out = []
for k, argv in enumerate(cases["argv"]):
    err = os.path.join(cases["cwd"], f".case{cases['tag']}_{k}.err")
    sys.stdout.flush(); sys.stderr.flush()
    pid = os.fork()
    if pid == 0:                                       # the case's own process
        code = 1
        try:
            os.chdir(cases["cwd"])
            null = os.open(os.devnull, os.O_RDWR)
            os.dup2(null, 0); os.dup2(null, 1)
            os.dup2(os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), 2)
            sys.argv = [cli.__file__, *argv]
            code = cli.main(argv)
        except SystemExit as e:                        # what sys.exit(main()) makes of it
            if e.code is None or isinstance(e.code, int):
                code = e.code or 0
            else:
                print(e.code, file=sys.stderr)
                code = 1
        except BaseException:
            traceback.print_exc()
            code = 1
        finally:
            sys.stdout.flush(); sys.stderr.flush()
            os._exit(code if isinstance(code, int) else 1)
    t_end = time.monotonic() + cases["timeout_s"]
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > t_end:
            os.kill(pid, signal.SIGKILL); os.waitpid(pid, 0); status = None
            break
        time.sleep(0.005)
    with open(err, encoding="utf-8", errors="replace") as f:
        text = f.read()
    os.unlink(err)
    out.append([None, "timed out (hang)"] if status is None else [os.waitstatus_to_exitcode(status), text])
json.dump(out, sys.stdout)
"""


def _whirl_cases(tag, cases, cwd, timeout_s=60.0) -> list[tuple[list[str], int | None, str]]:
    """``whirl ARGV`` for each of ``cases``, each in its own process (FORK_SERVER): [(argv, exit code, stderr)]."""
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, "-c", FORK_SERVER], cwd=cwd, env=env, capture_output=True, text=True,
                       input=json.dumps({"argv": cases, "cwd": str(cwd), "tag": tag, "timeout_s": timeout_s}),
                       timeout=timeout_s * len(cases) + 60)
    assert p.returncode == 0, p.stderr
    return [(argv, code, err) for argv, (code, err) in zip(cases, json.loads(p.stdout))]


def test_fuzz_cli_subprocess_devices_fifos_and_malformed_files(tmp_path):
    cases = _subprocess_cases(tmp_path)
    assert len(cases) == 24
    with ThreadPoolExecutor(max_workers=2) as ex:                 # two at a time, as before (wall time)
        results = [r for part in ex.map(lambda k: _whirl_cases(k, cases[k::2], tmp_path), (0, 1)) for r in part]
    bad = []
    for argv, code, err in results:
        lines = err.strip().splitlines()
        if code != 2 or "Traceback" in err or len(lines) != 1 or not lines[0].startswith(f"whirl {argv[0]}: error: "):
            bad.append((argv[:3], code, err[-300:]))
    assert not bad, bad
    assert not (tmp_path.parent.parent / "x").exists() and not (tmp_path / "recordings").exists()
