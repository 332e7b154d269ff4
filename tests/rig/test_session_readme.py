"""The README's "Library API" example, run as written (the README is its one source).

The test takes the fenced ``python`` block that follows the ``library-api-example`` marker in
README.md, runs it in a temporary directory and checks what it printed and the objects it left:
the run is done, the online and offline damping of each step agree, the calibration has an interval.
"""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"
MARKER = "<!-- library-api-example"


def readme_example() -> str:
    """The code block after the marker (fails, never skips, when the README lost it)."""
    text = README.read_text(encoding="utf-8")
    assert MARKER in text, f"{README}: no '{MARKER}' marker before the library example"
    m = re.search(r"```python\n(.*?)```", text[text.index(MARKER):], re.S)
    assert m is not None, f"{README}: no ```python block after the library-example marker"
    return m.group(1)


def test_the_readme_library_example_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "readme_example"}
    exec(compile(readme_example(), f"{README}:library-api-example", "exec"), ns)
    out = capsys.readouterr().out
    assert ns["result"].outcome == "done" and ns["result"].final_state == "DONE"
    assert (tmp_path / "short.mcap").is_file() and (tmp_path / "ground.mcap").is_file()
    online = re.findall(r"run: step (\d) at ([\d.]+) m/s, backward damping ([\d.]+)", out)
    offline = re.findall(r"offline: step (\d) at ([\d.]+) m/s, backward damping ([\d.]+) \+- ([\d.]+)", out)
    assert [s for s, *_ in online] == ["1", "2"] and [s for s, *_ in offline] == ["1", "2"], out
    for (s1, v1, z1), (s2, v2, z2, std) in zip(online, offline):
        assert (s1, v1, z1) == (s2, v2, z2) and 0.0 < float(std) < 0.005, out
    cal = ns["cal"]
    lo, hi = cal.v_crit_interval
    assert lo < cal.v_crit_after < hi and 10.5 < cal.v_crit_after < 13.0
    assert "pylon stiffness" in out and "90 % interval" in out
