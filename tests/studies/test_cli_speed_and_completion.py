"""``whirl --help`` imports no command module (lazy: its speed is measured by benchmarks/cli_help.py),
progress bars only on a terminal, and shell completion with argcomplete."""

import io
import os
import subprocess
import sys

from whirlrig.rig.progress import progress_bar, tracked

PROBE = ("import sys; from whirlrig.rig.cli import main\n"
         "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
         "print(sorted(m for m in sys.modules if m.startswith('whirlrig.rig.commands.') or m in ('numpy', 'yaml')))")


def test_top_level_help_imports_no_command():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_completion_of_commands_and_options(tmp_path):
    answers = {}
    for line in ("whirl sw", "whirl uq flexible_pylon --va", "whirl sweep flex"):
        target = tmp_path / "out.txt"
        env = dict(os.environ, COMP_LINE=line, COMP_POINT=str(len(line)), _ARGCOMPLETE="1", _ARGCOMPLETE_IFS=" ",
                   _ARGCOMPLETE_STDOUT_FILENAME=str(target))
        subprocess.run([sys.executable, "-c", "from whirlrig.rig.cli import main; main()"], env=env, check=False,
                       capture_output=True)
        answers[line] = target.read_text().split()
    assert answers["whirl sw"] == ["sweep"]
    assert answers["whirl uq flexible_pylon --va"] == ["--vary"]
    assert answers["whirl sweep flex"] == ["flexible_pylon"]


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_only_on_a_terminal(monkeypatch):
    monkeypatch.delenv("WHIRL_PROGRESS", raising=False)
    pipe, tty = io.StringIO(), Tty()
    for stream in (pipe, tty):
        with progress_bar(5, "whirl sweep", stream=stream) as advance:
            for _ in range(5):
                advance(1)
    assert pipe.getvalue() == ""
    assert "whirl sweep" in tty.getvalue()
    monkeypatch.setenv("WHIRL_PROGRESS", "0")
    quiet = Tty()
    assert list(tracked([1, 2, 3], "steps", stream=quiet)) == [1, 2, 3] and quiet.getvalue() == ""
