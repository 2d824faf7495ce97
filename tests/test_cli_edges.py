"""Clean edges of the command line: output folders checked before any computing, messages that name the right
option, key and file, no placeholders, plain help texts, an unknown backend refused."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import udesmc.studies.defaults as defaults
from udesmc.cli import COMMANDS, build_parser, main
from udesmc.cli._common import check_output_dir
from udesmc.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def _read_only_place(tmp_path) -> Path:
    """A folder where no file can be created: chmod 555 for a normal user, /proc for root."""
    if os.geteuid() == 0:
        return Path("/proc")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    return d


def _cases(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    ro = _read_only_place(tmp_path)
    return {"file": (f, "is a file, not a folder"),
            "read-only": (ro / "out", "cannot be created"),
            "under a file": (f / "sub" / "deeper", f"cannot be created: {f} is a file"),
            "read-only itself": (ro, "not writable")}


@pytest.mark.parametrize("case", ["file", "read-only", "under a file", "read-only itself"])
@pytest.mark.parametrize("argv", [["simulate", "--plot", "{}"], ["report", "--out", "{}"], ["init", "{}"]])
def test_output_folders_are_checked_before_any_computing(tmp_path, capsys, monkeypatch, case, argv):
    path, reason = _cases(tmp_path)[case]

    def no_compute(*a, **k):            # any configuration work means the check came too late
        raise AssertionError("computed before the output folder was checked")

    monkeypatch.setattr(defaults, "configuration", no_compute)
    args = [a.replace("{}", str(path)) for a in argv]
    assert main(args) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and reason in lines[0], cap.err
    assert cap.out == ""


def test_check_output_dir_accepts_new_and_existing_folders(tmp_path):
    assert check_output_dir(tmp_path, "--out") == tmp_path
    new = tmp_path / "a" / "b"
    assert check_output_dir(new, "--out") == new
    assert not (tmp_path / "a").exists()                  # nothing is created by the check
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ConfigError, match=r"--out = .*: is a file"):
        (tmp_path / "f").write_text("")
        check_output_dir(tmp_path / "f", "--out")


def test_no_placeholders_in_messages(tmp_path, capsys):
    assert main(["simulate", "--design", str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / 'missing.toml'}: file not found" in err and "<" not in err
    assert main(["report", "--section", "nope", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "--section = 'nope': must be one of" in err and "<" not in err
    assert main(["simulate", "--duration", "99"]) == 2
    err = capsys.readouterr().err
    assert "--duration = 99.0: must be between" in err and "<" not in err
    assert main(["verify-eq39", "--design", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_a_five_entry_lam_is_named_with_its_count(tmp_path, capsys):
    from udesmc.config import data_path
    text = data_path("paper_designs.toml").read_text().replace("lam = [7.0, 6.5, 6.5, 8.0, 7.0, 7.0]",
                                                               "lam = [7.0, 6.5, 6.5, 8.0, 7.0]")
    p = tmp_path / "d.toml"
    p.write_text(text)
    assert main(["verify-eq39", "--design", str(p)]) == 2
    err = capsys.readouterr().err
    assert "designs.paper-smc-ude.gains.lam" in err and "expected 6 numbers, one per joint, got 5" in err
    assert "observer_poles" not in err and str(p) in err


@pytest.mark.parametrize("command", ["udesmc"] + [c.replace("_", "-") for c in COMMANDS])
def test_help_texts_are_plain(command, capsys):
    argv = ["--help"] if command == "udesmc" else [command, "--help"]
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(argv)
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.strip() and "usage:" in out
    for raw in ("``", ":func:", ":mod:", ":class:", ":data:", "`"):
        assert raw not in out, (command, raw)


def test_unknown_backend_is_refused():
    env = dict(os.environ, UDESMC_BACKEND="nmpy", PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "udesmc", "model", "--json"], capture_output=True, text=True,
                       timeout=300, env=env)
    assert r.returncode == 2 and "UDESMC_BACKEND" in r.stderr and "nmpy" in r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""


def test_report_context_carries_the_designs(robot_files):
    from udesmc.config.design import load_designs
    from udesmc.report import ReportContext, check_consistent

    ctx = ReportContext()
    assert not ctx.gains_required                 # every section reads the designs
    assert ctx.designs == load_designs() and ctx.is_paper and ctx.notice is None and ctx.derived == ()
    other = ReportContext(params_path=str(robot_files["one_arm_two_links"]))
    assert [d.name for d in other.designs] == ["derived-smc", "derived-pd-ude", "derived-smc-ude"]
    assert other.derived == ("scenario", "designs") and not other.is_paper and "derived" in other.notice
    other.gains_required = True
    with pytest.raises(ConfigError, match=r"gains\.toml: n_joints = 6: .* has 2 joints"):
        check_consistent(other)                   # while the sections read the Tables 2-4 gains
    other.gains_required = False
    check_consistent(other)                       # sections that read the designs only
    from udesmc.config import data_path
    bad = ReportContext(params_path=str(robot_files["one_arm_two_links"]),
                        design_paths=(str(data_path("paper_designs.toml")),))
    with pytest.raises(ConfigError, match="expected 2 numbers"):
        check_consistent(bad)


def test_ctrl_c_silences_the_libraries_logging_then_interrupts_and_main_restores_the_handler(monkeypatch, capsys):
    """After Ctrl-C a Dask client shutting down logs its event loop's errors (a traceback on stderr): the command's
    SIGINT handler disables logging before it interrupts, main() reports "interrupted" (exit 130) and puts the
    previous handler back."""
    import logging
    import signal

    from udesmc import cli

    before = signal.getsignal(signal.SIGINT)
    seen = {}

    def fake(args):
        seen["handler"] = signal.getsignal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)               # as a user's Ctrl-C would
        seen["after"] = True                             # not reached

    monkeypatch.setattr(cli, "build_parser", lambda: _Parser(fake))
    try:
        code = cli.main([])
        assert logging.getLogger("tornado.application").isEnabledFor(logging.ERROR) is False
    finally:
        logging.disable(logging.NOTSET)
    assert code == 130 and "interrupted" in capsys.readouterr().err
    assert seen["handler"] is cli._on_interrupt and "after" not in seen
    assert signal.getsignal(signal.SIGINT) is before


class _Parser:
    def __init__(self, func):
        self.func = func

    def parse_args(self, argv):
        import argparse
        return argparse.Namespace(func=self.func)
