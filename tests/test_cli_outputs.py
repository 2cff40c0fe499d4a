"""Output paths are checked before any work, and a closed stdout ends a verb quietly.

A path whose folder cannot be made or written is refused at once, naming the option (the run,
which may take minutes, is not started); a missing folder is created.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from drillopt.cli import main
from drillopt.cli.common import check_output


@pytest.fixture
def afile(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("not a folder")
    return tmp_path


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--plot", "afile/x.png"], "--plot: got 'afile/x.png'"),
        (["simulate", "--out", "afile/sub/x.nc"], "--out: got 'afile/sub/x.nc'"),
        (["modes", "--plot", "afile/m.png"], "--plot: got 'afile/m.png'"),
        (["montecarlo", "--samples", "2", "--sigma", "5 kN", "--store", "afile/s.zarr"], "--store"),
        (["montecarlo", "--samples", "2", "--sigma", "5 kN", "--plot-dir", "afile"], "--plot-dir"),
        (["modes", "--plot", "."], "which is a folder; expected a file name"),
    ],
)
def test_unwritable_outputs_are_refused_before_any_work(afile, capsys, monkeypatch, argv, message):
    def no_work(*args, **kwargs):  # the verb must not start
        raise AssertionError("the verb ran")

    monkeypatch.setattr("drillopt.cli.simulate.cmd_simulate", no_work, raising=True)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_file_in_the_way_is_named():
    with pytest.raises(ValueError, match="'/proc/cpuinfo' is a file, not a folder"):
        check_output("/proc/cpuinfo/x.nc", "--out")


@pytest.mark.skipif(sys.platform != "linux", reason="/proc is Linux's")
def test_a_folder_that_cannot_be_written_is_named():
    with pytest.raises(ValueError, match="--store: got '/proc/x.zarr'.*'/proc' is not writable"):
        check_output("/proc/x.zarr", "--store", "store")


def test_missing_folders_are_created(tmp_path, capsys):
    out = tmp_path / "new" / "deeper" / "modes.png"
    assert main(["modes", "--plot", str(out), "--json"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    folder = tmp_path / "figs" / "a"
    assert check_output(str(folder), "--plot-dir", "folder") == folder and folder.is_dir()


def test_a_closed_stdout_ends_quietly():
    """``drillopt modes --json | head -0``: no BrokenPipeError traceback, exit 141 (SIGPIPE)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "drillopt.cli", "modes", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait() == 141
    assert "Traceback" not in err and err == ""


def test_a_result_is_written_whole_or_not_at_all(tmp_path):
    from drillopt.io.atomic import ResultNotWritten, write_atomic, write_result

    target = tmp_path / "r.json"
    target.write_text("old")

    def fails(path):
        path.write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        write_atomic(target, fails)
    assert target.read_text() == "old" and sorted(tmp_path.iterdir()) == [target]
    write_atomic(target, lambda p: p.write_text("new"))
    assert target.read_text() == "new" and sorted(tmp_path.iterdir()) == [target]
    # the file has the mode a plain write would give it, not the temporary file's 0600
    fresh = tmp_path / "fresh.json"
    fresh.write_text("plain")
    plain_mode = fresh.stat().st_mode
    fresh.unlink()
    write_atomic(fresh, lambda p: p.write_text("atomic"))
    assert fresh.stat().st_mode == plain_mode
    fresh.unlink()

    calls = []

    def fails_there(path):
        calls.append(path)
        if path.parent == tmp_path:
            raise OSError(28, "No space left on device")
        path.write_text("the result")

    with pytest.raises(ResultNotWritten, match="No space left on device.*written to") as err:
        write_result(target, fails_there, "the JSON result")
    assert err.value.fallback.read_text() == "the result"
    assert target.read_text() == "new"


def test_simulate_writes_its_outputs(tmp_path, capsys):
    out, png = tmp_path / "runs" / "r.nc", tmp_path / "figs" / "r.png"
    argv = ["simulate", "--t-end", "0.1", "--quiet", "--no-compile", "--out", str(out)]
    assert main([*argv, "--plot", str(png), "--json"]) == 0
    assert out.stat().st_size > 0 and png.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in out.parent.iterdir()) == ["r.nc"]  # no temporary file left
