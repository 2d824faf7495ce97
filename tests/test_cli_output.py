"""What the CLI prints around its numbers: aligned tables, and progress that suits where stderr goes."""

from __future__ import annotations

import io

from udesmc.cli import _common
from udesmc.cli._common import on_terminal, table_lines


def test_columns_are_as_wide_as_their_widest_cell():
    lines = table_lines(["design", "joint 1"], [["derived-smc-ude-with-a-long-name", 6.182], ["smc", 1234567.0]])
    assert len({len(line) for line in lines}) == 1, lines
    # every column's right edge in the same place on every line
    edges = [line.index("joint 1") + len("joint 1") for line in lines[:1]]
    assert all(line[: edges[0]].rstrip().endswith(("joint 1", "6.182", "1.23457e+06")) for line in lines), lines


def test_a_log_file_gets_plain_lines_not_a_bar(monkeypatch, capsys):
    from udesmc.cli.campaign import _progress_bar
    from udesmc.cli.report import _Progress

    assert not on_terminal(io.StringIO())
    cb, close = _progress_bar()                     # stderr is captured: not a terminal
    for done in range(0, 101):
        cb(done, 100)
    close()
    p = _Progress()
    for i in range(5):
        p("tracking", f"step {i}", i, 5)
    p.close()
    err = capsys.readouterr().err
    assert "\r" not in err and "\x1b" not in err, repr(err[:200])
    lines = err.splitlines()
    assert sum("runs" in line for line in lines) == 11       # one line per tenth, 0 to 100 %
    assert lines[-1].startswith("tracking: ") and lines[-1].endswith(" s")


def test_a_terminal_gets_a_bar(monkeypatch, capsys):
    monkeypatch.setattr(_common, "on_terminal", lambda stream=None: True)
    import udesmc.cli.campaign as campaign
    monkeypatch.setattr(campaign, "on_terminal", lambda stream=None: True)
    cb, close = campaign._progress_bar()
    cb(0, 10)
    cb(10, 10)
    close()
    assert "\r" in capsys.readouterr().err
