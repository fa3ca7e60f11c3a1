"""Where the command line writes: a config's relative outputs stay in its folder, links and
other people's files are not written through or replaced without --force, and a config with
no [output] table writes into a fresh folder that it names.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from manipquat.cli import app as cli
from manipquat.cli._files import check_output, is_ours
from manipquat.exceptions import ConfigError
from manipquat.sim import SimResult

RUN = 'robot = "rigid-body"\nduration = 0.05\n'


def config(folder: Path, output: str, name: str = "run.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    p.write_text(RUN + "[output]\n" + output, encoding="utf-8")
    return p


def error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("manipquat simulate: error: "), err
    return err[0]


def test_a_relative_output_cannot_leave_the_configs_folder(tmp_path, capsys):
    """``npz = "../victim/precious.txt"``: refused, the file keeps its bytes; the message says
    how to write elsewhere (an absolute path).
    """
    victim = tmp_path / "victim" / "precious.txt"
    victim.parent.mkdir()
    victim.write_text("precious")
    cfg = config(tmp_path / "cfg", 'npz = "../victim/precious.txt"\n')
    assert cli.main(["simulate", str(cfg)]) == 2
    line = error_line(capsys)
    assert "leads out of the config's folder" in line and "absolute path" in line
    assert victim.read_text() == "precious"


def test_a_symbolic_link_inside_the_folder_is_not_followed_out(tmp_path, capsys):
    """A link in the config's folder that points outside it is refused like ``..``."""
    outside = tmp_path / "outside"
    outside.mkdir()
    cfg = config(tmp_path / "cfg", 'npz = "out/run.npz"\n')
    (cfg.parent / "out").symlink_to(outside)
    assert cli.main(["simulate", str(cfg)]) == 2
    assert "leads out of the config's folder" in error_line(capsys)
    assert list(outside.iterdir()) == []


def test_a_link_as_the_output_needs_force(tmp_path):
    """An output that is itself a symbolic link (here to a file in the same folder) is refused;
    with force it is written through.
    """
    target = tmp_path / "real.npz"
    link = tmp_path / "link.npz"
    link.symlink_to(target)
    with pytest.raises(ConfigError, match="symbolic link"):
        check_output(link, option="--out")
    assert check_output(link, option="--out", force=True) == link


def test_someone_elses_file_is_not_replaced_without_force(tmp_path, capsys):
    """An absolute [output] path to an existing file manipquat did not write: refused with
    the way out (--force); with --force the run replaces it and the result loads.
    """
    precious = tmp_path / "precious.npz"
    precious.write_bytes(b"not a run")
    cfg = config(tmp_path / "cfg", f"npz = {str(precious)!r}\n".replace("'", '"'))
    assert cli.main(["simulate", str(cfg)]) == 2
    line = error_line(capsys)
    assert "was not written by manipquat" in line and "--force" in line
    assert precious.read_bytes() == b"not a run"
    assert cli.main(["simulate", str(cfg), "--force"]) == 0
    assert SimResult.load(precious).t[-1] == pytest.approx(0.05)
    capsys.readouterr()


def test_our_own_outputs_are_replaced_on_a_second_run(tmp_path, capsys):
    """Running a config twice replaces its own run, replay and plot (is_ours of each)."""
    cfg = config(tmp_path, 'npz = "r.npz"\nhtml = "r.html"\nplot = "r.png"\n')
    assert cli.main(["simulate", str(cfg)]) == 0
    for name in ("r.npz", "r.html", "r.png"):
        assert is_ours(tmp_path / name), name
    assert cli.main(["simulate", str(cfg)]) == 0
    capsys.readouterr()


def test_is_ours_reads_the_content_not_the_name(tmp_path):
    """A PNG, HTML page, CSV or zip that manipquat did not write is not ours; empty files are."""
    samples = {
        "a.png": b"\x89PNG\r\n\x1a\n" + b"\0" * 40,
        "a.html": b"<!DOCTYPE html><html><head><title>my page</title>",
        "a.csv": b"x,y\n1,2\n",
        "a.npz": b"PK\x05\x06" + b"\0" * 18,  # an empty zip archive
        "a.txt": b"hello",
    }
    for name, data in samples.items():
        (tmp_path / name).write_bytes(data)
        assert not is_ours(tmp_path / name), name
    (tmp_path / "e.png").write_bytes(b"")
    assert is_ours(tmp_path / "e.png")


def test_folders_and_special_files_are_refused(tmp_path):
    """A folder named like a file, and a device, are not written without --force."""
    (tmp_path / "d.csv").mkdir()
    with pytest.raises(ConfigError, match="is a folder"):
        check_output(tmp_path / "d.csv", option="--out")
    with pytest.raises(ConfigError, match="not a regular file"):
        check_output("/dev/null", option="--out")


def test_a_config_without_output_writes_to_a_fresh_folder(tmp_path, capsys, monkeypatch):
    """No [output] table: the run goes to a new folder under the temporary folder, which is
    printed; nothing lands in the current folder.
    """
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
    cfg = tmp_path / "plain.toml"
    cfg.write_text(RUN, encoding="utf-8")
    assert cli.main(["simulate", str(cfg)]) == 0
    out = capsys.readouterr().out
    assert "has no [output] table" in out
    assert "manipquat simulate: rigid-body" in out and "manipquat demo" not in out
    (folder,) = (tmp_path / "tmp").iterdir()
    assert folder.name.startswith("manipquat-simulate-")
    npz = folder / "plain.npz"
    assert re.search(re.escape(str(npz.resolve())), out)
    assert SimResult.load(npz).meta["robot"] == "rigid-body"
    assert os.listdir(cwd) == []
