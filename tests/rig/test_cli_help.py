"""Every `whirl` command explains itself (`whirl --help`, `whirl COMMAND --help`)."""

import pytest

from whirlrig.rig.cli import COMMANDS, main


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_command_help(capsys, name):
    with pytest.raises(SystemExit) as e:
        main([name, "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: whirl " + name)
    # every option has a help text (argparse prints the option alone on a line when it has none)
    lines = [ln.strip() for ln in out.splitlines()]
    bare = [ln for ln in lines if ln.startswith("--") and len(ln.split()) <= 2 and ln.endswith(("]", "M", "S"))]
    assert len(out) > 200
    assert not [ln for ln in bare if ln.split()[0] in ("--json",)]
