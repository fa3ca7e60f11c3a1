"""Figures of a run (matplotlib, the optional extra ``manipquat[plot]``, imported lazily).

:func:`figure` draws six panels from a :class:`~manipquat.SimResult` alone:

1. the error angle θ(t) = angle of the error quaternion [deg] on a log scale, against the
   closed form (dashed), with the 2 % band of its initial value and the settling times
   (measured, predicted: :func:`angle_settling_time`) marked, as ``manipquat demo`` prints them;
2. the four components of the error quaternion minus one, ``error − (1, 0, 0, 0)``
   (μ for the body law (2.14)/(2.6), μ* for the inertial law (2.15)/(2.7): the quaternion the
   law makes linear, ``SimResult.error``), solid, against the closed-form
   solution of (2.2)/(2.3) (``SimResult.predicted_error()``), dashed black;
3. the tensor |λ|(t) and the scalar ω0(t) of the law's integrated states;
4. the commanded angular acceleration ε(t) [rad/s²] in the law's frame;
5. the plant coordinates q(t) (joints [rad]; λ⁺ for a rigid body) with the
   position limits (dotted), when ``run.meta["limits"]`` or ``limits`` has them;
6. the accelerations q̈(t) [rad/s²] (ω_X' for a rigid body) with the acceleration limits.

:func:`plot_run` writes it as a PNG of exactly ``size`` pixels.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigError, VisualizationError

__all__ = ["DEFAULT_SIZE", "angle_settling_time", "figure", "plot_run"]

DEFAULT_SIZE = (1200, 1750)
"""Size of :func:`plot_run`'s PNG, (width, height) [pixels]."""

_DPI = 100


def _mpl() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise VisualizationError(
            f"plots need matplotlib: pip install 'manipquat[plot]' ({exc})"
        ) from None
    return plt


def angle_settling_time(t: Any, angle: Any, tol: float = 0.02) -> float:
    """Settling time of an error angle [s], measured from ``t[0]``.

    The time after which the angle stays within ``tol`` × its initial value (0 if it never
    leaves that band).

    Args:
        t: sample times [s], increasing.
        angle: error angle at those times [rad].
        tol: the band as a fraction of ``angle[0]``.
    """
    t = np.asarray(t, dtype=float)
    angle = np.asarray(angle, dtype=float)
    above = np.nonzero(angle > tol * angle[0])[0]
    if above.size == 0:
        return 0.0
    i = int(above[-1])
    return float(t[min(i + 1, len(t) - 1)] - t[0])


def _limit_values(limits: dict[str, Any], key: str, n: int) -> list[float | None]:
    vals = list(limits.get(key) or [])
    if len(vals) != n:
        return [None] * n
    return [None if v is None or not np.isfinite(v) else float(v) for v in vals]


def figure(
    run: Any, limits: dict[str, Any] | None = None, *, size: tuple[int, int] = DEFAULT_SIZE
) -> Any:
    """The six-panel figure of ``run`` (a matplotlib ``Figure``; not saved).

    Args:
        run: a :class:`~manipquat.SimResult`.
        limits: joint limits ``{"lower", "upper", "accel": lists}`` (default
            ``run.meta["limits"]``, written by :func:`manipquat.cli.demos.run_demo`).
        size: figure size (width, height) [pixels] at 100 dpi.

    Returns:
        The figure; its axes carry ``gid`` labels ``"angle"``, ``"error"``, ``"states"``,
        ``"eps"``, ``"q"``, ``"ddq"``.
    """
    plt = _mpl()
    lim = dict(run.meta.get("limits") or {}) if limits is None else dict(limits)
    t = np.asarray(run.t) - float(run.t[0])
    frame = run.meta.get("frame", "body")
    sym = "μ" if frame == "body" else "μ*"
    one = np.array([1.0, 0.0, 0.0, 0.0])
    err = np.asarray(run.error) - one
    pred = np.asarray(run.predicted_error()) - one
    fig, axes6 = plt.subplots(
        6,
        1,
        figsize=(size[0] / _DPI, size[1] / _DPI),
        dpi=_DPI,
        sharex=True,
        gridspec_kw={"height_ratios": [1.2, 1, 1, 1, 1, 1]},
    )
    _angle_panel(axes6[0], t, run)
    axes = axes6[1:]
    m = run.meta
    fig.suptitle(
        f"manipquat: {m.get('robot', m.get('plant', ''))}, {frame} law, k = {m.get('k')}, "
        f"l = {m.get('l')}   (max |{sym} − closed form| = {run.deviation():.1e})"
    )
    colors = ["C0", "C1", "C2", "C3"]
    ax = axes[0]
    ax.set_gid("error")
    for i in range(4):
        lbl = f"{sym}{i} − 1" if i == 0 else f"{sym}{i}"
        ax.plot(t, err[:, i], color=colors[i], lw=2.0, label=lbl, gid=f"error{i}")
    for i in range(4):
        ax.plot(
            t,
            pred[:, i],
            color="k",
            ls="--",
            lw=1.0,
            gid=f"predicted{i}",
            label="closed form (2.2)/(2.3)" if i == 0 else None,
        )
    ax.set_ylabel(f"{sym} − 1")
    ax.legend(loc="upper right", ncol=5, fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[1]
    ax.set_gid("states")
    ax.plot(t, run.tensor, color="C4", lw=1.8, label="|λ|", gid="tensor")
    ax.set_ylabel("|λ|")
    ax2 = ax.twinx()
    ax2.plot(t, run.omega0, color="C5", lw=1.8, label="ω0 [1/s]", gid="omega0")
    ax2.set_ylabel("ω0 [1/s]")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[2]
    ax.set_gid("eps")
    for i in range(3):
        ax.plot(t, run.eps[:, i], color=colors[i], lw=1.5, label=f"ε{i + 1}", gid=f"eps{i}")
    ax.set_ylabel(f"ε ({frame}) [rad/s²]")
    ax.legend(loc="upper right", ncol=3, fontsize=8)
    ax.grid(alpha=0.3)

    rigid = run.q.shape[1] == 4 and not lim
    ax = axes[3]
    ax.set_gid("q")
    n = run.q.shape[1]
    for i in range(n):
        c = f"C{i % 10}"
        ax.plot(
            t, run.q[:, i], color=c, lw=1.5, label=f"λ⁺{i}" if rigid else f"q{i + 1}", gid=f"q{i}"
        )
    for key in ("lower", "upper"):
        for i, v in enumerate(_limit_values(lim, key, n)):
            if v is not None and abs(v) < 1e6:
                ax.axhline(v, color=f"C{i % 10}", ls=":", lw=1.0, gid=f"{key}{i}")
    ax.set_ylabel("λ⁺" if rigid else "q [rad]")
    ax.legend(loc="upper right", ncol=min(n, 7), fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[4]
    ax.set_gid("ddq")
    nv = run.ddq.shape[1]
    for i in range(nv):
        c = f"C{i % 10}"
        ax.plot(
            t,
            run.ddq[:, i],
            color=c,
            lw=1.5,
            label=f"q̈{i + 1}" if not rigid else f"ω'{i + 1}",
            gid=f"ddq{i}",
        )
    for i, v in enumerate(_limit_values(lim, "accel", nv)):
        if v is not None:
            ax.axhline(v, color=f"C{i % 10}", ls=":", lw=1.0, gid=f"accel+{i}")
            ax.axhline(-v, color=f"C{i % 10}", ls=":", lw=1.0, gid=f"accel-{i}")
    acc = [v for v in _limit_values(lim, "accel", nv) if v is not None]
    peak = float(np.max(np.abs(run.ddq))) if run.ddq.size else 0.0
    if acc and peak > 0 and min(acc) > 3.0 * peak:  # limits far off: keep the curves readable
        ax.set_ylim(-1.3 * peak, 1.3 * peak)
        ax.text(
            0.01,
            0.05,
            f"acceleration limits ±{min(acc):g}… rad/s² (off scale)",
            transform=ax.transAxes,
            fontsize=8,
        )
    ax.set_ylabel("ω_X' [rad/s²]" if rigid else "q̈ [rad/s²]")
    ax.set_xlabel("t [s]")
    ax.legend(loc="upper right", ncol=min(nv, 7), fontsize=8)
    ax.grid(alpha=0.3)
    fig.subplots_adjust(left=0.08, right=0.92, top=0.96, bottom=0.04, hspace=0.12)
    return fig


def _angle_panel(ax: Any, t: Any, run: Any) -> None:
    """The error angle θ(t) [deg], log scale, closed form dashed, settling times marked."""
    from .. import quaternion as quat

    ax.set_gid("angle")
    ang = np.rad2deg(quat.angle(np.asarray(run.error)))
    pred = np.rad2deg(quat.angle(np.asarray(run.predicted_error())))
    floor = max(float(ang[0]) * 1e-8, 1e-12)  # log scale: exact zeros drawn at the floor
    ax.semilogy(t, np.maximum(ang, floor), color="C0", lw=2.0, label="θ, measured", gid="theta")
    ax.semilogy(
        t, np.maximum(pred, floor), color="k", ls="--", lw=1.0, label="θ, closed form",
        gid="theta_predicted",
    )  # fmt: skip
    tol = 0.02
    ax.axhline(tol * ang[0], color="0.5", ls=":", lw=1.0, label="2 % of θ(0)", gid="band")
    ts = angle_settling_time(t, ang, tol)
    tp = angle_settling_time(t, pred, tol)
    ax.axvline(ts, color="C3", lw=1.2, label=f"settled (measured) {ts:.2f} s", gid="settling")
    ax.axvline(
        tp, color="k", ls="--", lw=1.0, label=f"settled (closed form) {tp:.2f} s",
        gid="settling_predicted",
    )  # fmt: skip
    ax.set_ylabel("error angle θ [deg]")
    ax.legend(loc="upper right", ncol=3, fontsize=8)
    ax.grid(alpha=0.3, which="both")


def plot_run(
    run: Any,
    path: str | os.PathLike[str],
    limits: dict[str, Any] | None = None,
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
) -> Path:
    """Write :func:`figure` of ``run`` to a PNG of exactly ``size`` pixels; returns the path.

    Raises:
        VisualizationError: matplotlib is not installed.
        ConfigError: the file cannot be written.
    """
    plt = _mpl()
    fig = figure(run, limits, size=size)
    p = Path(path)
    try:
        fig.savefig(p, dpi=_DPI, format="png", metadata={"Software": "manipquat"})
    except OSError as exc:
        raise ConfigError(f"cannot write {str(p)!r}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return p
