"""``manipquat bench`` writes nothing unless asked (``--json PATH``) and speaks the user's terms.

The measurements themselves take minutes; here they are replaced by stand-ins with the same
structure, so what is tested is the command around them: its output and its files.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytest.importorskip("benchmarks.run", reason="needs the source checkout")
from benchmarks import run as bench  # noqa: E402

STEP_ROWS = [
    "bare_pinocchio", "bare_pinocchio [steady]", "documented loop (numba)",
    "documented loop (numba) [steady]", "documented loop (python)",
    "FastLoop.step (fused, numba)", "numpy baseline step", "ctrl.update",
    "ctrl.health (one read)",
]  # fmt: skip


@pytest.fixture
def stand_ins(monkeypatch):
    """Replace the three measurements by fixed figures of the same shape."""

    def step(name, n):
        return {row: {"median_us": 1.0 + i, "p99_us": 2.0 + i} for i, row in enumerate(STEP_ROWS)}

    def rtf(name, repeats):
        return {"simulate(sampled) rtf": 10.0, "simulate_fast[numba] rtf": 200.0,
                "simulate_fast[numba] us_per_step": 5.0, "simulate_fast rtf": 200.0,
                "speedup": 20.0}  # fmt: skip

    def batch(n, steps):
        return {"N": n, "numpy step_median_us": 3000.0, "numpy step_p99_us": 3500.0,
                "numpy body_steps_per_s": 3e6, "per-body numpy loop body_steps_per_s": 5e3,
                "body_steps_per_s": 3e6}  # fmt: skip

    monkeypatch.setattr(bench, "step_benchmarks", step)
    monkeypatch.setattr(bench, "rtf_benchmarks", rtf)
    monkeypatch.setattr(bench, "batch_benchmark", batch)


def digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest() if p.exists() else ""


def test_bench_writes_nothing_unless_asked(stand_ins, tmp_path, monkeypatch, capsys):
    """Without --json: the checkout's benchmarks/results.json keeps its bytes and the current
    folder stays empty; with --json PATH: exactly that file, holding the printed figures.
    """
    monkeypatch.chdir(tmp_path)
    tracked = ROOT / "benchmarks" / "results.json"
    before = digest(tracked)
    assert bench.main(["--quick"]) == 0
    out = capsys.readouterr().out
    assert digest(tracked) == before
    assert list(tmp_path.iterdir()) == []
    assert "FastLoop.step (fused, numba)" in out
    dest = tmp_path / "r.json"
    assert bench.main(["--quick", "--json", str(dest)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]
    data = json.loads(dest.read_text())
    assert data["step"]["wrist"]["ctrl.update"]["median_us"] == 1.0 + STEP_ROWS.index("ctrl.update")
    assert digest(tracked) == before


def test_bench_output_has_no_planning_words(stand_ins, tmp_path, monkeypatch, capsys):
    """The printed table says what each figure is, with no 'target', 'MISSED' or 'issue'."""
    monkeypatch.chdir(tmp_path)
    assert bench.main(["--quick"]) == 0
    cap = capsys.readouterr()
    text = (cap.out + cap.err).lower()
    for word in ("target", "missed", "issue"):
        assert word not in text, word
    readme = (ROOT / "benchmarks" / "README.md").read_text(encoding="utf-8").lower()
    for word in ("target", "missed", "the issue"):
        assert word not in readme, word
