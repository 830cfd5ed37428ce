"""Figure and text report of an evaluation.

:func:`plot_evaluation`: one panel per variable, the predicted curve over the normative
mean ± 1 SD; :func:`format_report`: the metric table and the gait descriptors as text.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from solver.solution import STANDARD_GRAVITY, GaitCycle, assemble_full_cycle
from tuner.curves import predicted_curves
from tuner.metrics import Metrics
from tuner.normative import NormativeSet

PLOT_SUFFIXES = (".png", ".svg")
_PLOT_COLUMNS = 5


def plot_evaluation(
    cycle: GaitCycle,
    normative: NormativeSet,
    metrics: Metrics,
    path: str | Path,
    *,
    also: Sequence[str | Path] = (),
    gravity: float = STANDARD_GRAVITY,
) -> Path:
    """Draw one panel per variable: the predicted curve over the normative mean ± 1 SD.

    Panels are grouped by category (each category starts a row); each title gives R²
    and, outside the excitations, the RMSE in SD. The predicted curves are recomputed with
    the threshold and pelvis offset recorded in ``metrics``.

    Parameters
    ----------
    path : ``.png`` or ``.svg`` file to write.
    also : further files of the same figure (another format: drawn once, saved to each;
        drawing costs more than a warm solve).

    Returns
    -------
    Path
        The file written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import FixedLocator, MaxNLocator

    path = Path(path)
    for file in (path, *map(Path, also)):
        if file.suffix.lower() not in PLOT_SUFFIXES:
            raise ValueError(f"plot file must end in {' or '.join(PLOT_SUFFIXES)}: {file}")
    if cycle.half_cycle:
        cycle = assemble_full_cycle(cycle)
    curves = predicted_curves(
        cycle,
        normative,
        threshold_bw=metrics.threshold_bw,
        pelvis_tilt_offset_deg=metrics.pelvis_tilt_offset_deg,
        gravity=gravity,
    )
    layout: list[list[str]] = []
    for c in metrics.categories:
        members = list(normative.variables_in(c.category))
        for i in range(0, len(members), _PLOT_COLUMNS):
            layout.append(members[i : i + _PLOT_COLUMNS])
    ncols = max((len(r) for r in layout), default=1)
    width, height = 3.2 * ncols, 2.6 * len(layout)
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    # Fixed margins [in] rather than a layout engine: every panel has the same labels, and
    # a constrained layout measured every tick label of every panel on each save.
    fig.subplots_adjust(
        left=0.55 / width,
        right=1.0 - 0.15 / width,
        bottom=0.5 / height,
        top=1.0 - 0.55 / height,
        wspace=0.35,
        hspace=0.55,
    )
    axes = fig.subplots(len(layout), ncols, squeeze=False)
    for row, members in enumerate(layout):
        for col in range(ncols):
            ax = axes[row][col]
            if col >= len(members):
                ax.set_axis_off()
                continue
            variable = members[col]
            k = normative.index(variable)
            score = metrics.variable(variable)
            mean, sd = normative.mean[k], normative.sd[k]
            ax.fill_between(normative.grid, mean - sd, mean + sd, color="0.85", label="± 1 SD")
            ax.plot(normative.grid, mean, color="0.4", lw=1.2, label="normative mean")
            ax.plot(curves.grid, curves.curve(variable), color="C3", lw=1.6, label="predicted")
            title = f"{variable}\nR² {score.r2:.2f}"
            if score.rmse_sd is not None:
                title += f"   RMSE {score.rmse_sd:.2f} SD"
            ax.set_title(title, fontsize=8)
            ax.set_xlim(0.0, 100.0)
            unit = "fraction of peak" if score.category == "excitations" else score.unit
            ax.set_ylabel(f"{score.category} [{unit}]", fontsize=7)
            ax.tick_params(labelsize=7)
            ax.xaxis.set_major_locator(FixedLocator([0, 25, 50, 75, 100]))
            ax.yaxis.set_major_locator(MaxNLocator(nbins=4))
    fig.supxlabel("% gait cycle from right heel strike", fontsize=8, y=0.12 / height)
    axes[0][0].legend(fontsize=6, loc="upper right")
    fig.suptitle(
        f"{metrics.normative}: R² {metrics.r2_overall:.2f}, RMSE {metrics.rmse_sd_overall:.2f} "
        f"SD; speed {metrics.gait.speed_m_s:.2f} m/s",
        fontsize=10,
    )
    for file in (path, *map(Path, also)):
        fig.savefig(file)
    return path


def format_report(metrics: Metrics) -> str:
    """The metric table and the gait descriptors as text."""
    table = metrics.table()
    text: str = table.to_string(index=False, float_format=lambda x: f"{x:.3f}", na_rep="-")
    g = metrics.gait
    speed = metrics.normative_speed_m_s
    lines = [
        f"normative set: {metrics.normative}"
        + (f" (speed {speed:.2f} m/s)" if speed is not None else ""),
        text,
        f"speed {g.speed_m_s:.3f} m/s, stride {g.stride_length_m:.3f} m in "
        f"{g.stride_duration_s:.3f} s, stance {100 * g.stance_fraction:.1f} % "
        f"(threshold {metrics.threshold_bw:g} BW), pelvis tilt offset "
        f"{metrics.pelvis_tilt_offset_deg:.2f} deg",
    ]
    return "\n".join(lines)
