"""Events and timing of a periodic gait cycle.

Stance spells (:func:`stance_spells`): spells of the vertical GRF above a contact
threshold (in body weights) that reach :data:`STANCE_LOAD_BW`, so a swing foot grazing the
ground stays in swing; right heel strike (:func:`heel_strike_time`): the onset of the
right foot's stance after its longest swing; :func:`resample_periodic`: the cycle rotated
to start at an instant and resampled (periodic linear interpolation) onto a grid in % of
the cycle; spatio-temporal descriptors (:class:`GaitDescriptors`,
:func:`gait_descriptors`); :class:`NotAWalkError` for a cycle that is not a walk.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from solver.solution import STANDARD_GRAVITY, FloatArray, GaitCycle
from tuner.conventions import TRANSLATION

#: Default contact threshold [BW]: the vertical GRF at which a foot is taken to touch
#: the ground, whose crossing times heel strike and stance.
DEFAULT_THRESHOLD_BW = 0.02

#: Peak vertical GRF a contact must reach to count as stance [BW] (hysteresis). A stance
#: foot bears the body weight (≈ 1 BW in single support; the normative vertical GRF peaks
#: near 1.1 BW), a swing foot grazing the ground a few hundredths (issue 11's graze moved
#: the cycle start with the old first-rise-above-threshold rule). 0.2 BW is four
#: times the highest contact threshold in use (0.05 BW, the walk check of
#: :mod:`solver.solution`) and far below any stance peak. A load rather than a minimum
#: duration: how long a graze stays above the threshold depends on the threshold, and a
#: loaded touchdown cut short by a bounce is still the landing.
STANCE_LOAD_BW = 0.2


class NotAWalkError(Exception):
    """A gait cycle that cannot be scored as walking (a foot that never lands or never
    swings). Not a ``ValueError``: the input is well formed, the gait is not a walk — a
    result of the inner problem, which the tuner classifies and penalises."""


def _periodic_samples(time: FloatArray) -> tuple[FloatArray, float]:
    """Samples 0…N−2 and the period: the last sample of a cycle repeats the first."""
    return time[:-1], float(time[-1] - time[0])


def _crossings(t: FloatArray, f: FloatArray, i: npt.NDArray[np.intp], level: float) -> FloatArray:
    """Times [s] where the segments from samples ``i`` to ``i + 1`` cross ``level``."""
    return t[i] + (level - f[i]) / (f[i + 1] - f[i]) * (t[i + 1] - t[i])


def stance_spells(
    time: npt.ArrayLike, grf_vertical_bw: npt.ArrayLike, threshold_bw: float = DEFAULT_THRESHOLD_BW
) -> FloatArray:
    """Stance spells of a foot in a periodic cycle: onset and end times [s].

    A contact is a spell of the vertical GRF at or above ``threshold_bw``; it is a stance
    only if it reaches :data:`STANCE_LOAD_BW`, so a graze by the swing foot counts as
    swing whatever the threshold. Onset and end are the threshold crossings, located by
    linear interpolation between samples.

    Parameters
    ----------
    time : (N,) sample times of one cycle, last sample one period after the first [s].
    grf_vertical_bw : (N,) vertical GRF of the foot [BW].
    threshold_bw : contact threshold, in (0, :data:`STANCE_LOAD_BW`) [BW].

    Returns
    -------
    ndarray
        (k, 2), k ≥ 1, in order of onset: onset in [time[0], time[-1]), end after it
        (past time[-1] for a stance across the cycle's end) [s].
    """
    t = np.asarray(time, dtype=np.float64)
    f = np.asarray(grf_vertical_bw, dtype=np.float64)
    if t.shape != f.shape or t.ndim != 1 or t.size < 3:
        raise ValueError("time and GRF must be 1-D arrays of equal length ≥ 3")
    if not 0.0 < threshold_bw < STANCE_LOAD_BW:
        raise ValueError(
            f"the contact threshold must lie in (0, {STANCE_LOAD_BW:g}) BW, got {threshold_bw:g}"
        )
    ts, period = _periodic_samples(t)
    fs = f[:-1]
    above = fs >= threshold_bw
    if above.all():
        raise NotAWalkError(
            f"the right vertical GRF never falls below {threshold_bw:g} BW: no swing phase"
        )
    # Unroll the cycle from a sample below the threshold, closed by that sample one period
    # later: every contact then has a sample below the threshold on both sides.
    start = int(np.argmin(above))
    tr = np.concatenate([ts[start:], ts[:start] + period, ts[start : start + 1] + period])
    fr = np.concatenate([fs[start:], fs[:start], fs[start : start + 1]])
    edges = np.flatnonzero(np.diff((fr >= threshold_bw).astype(np.int8)))
    first, last = edges[0::2] + 1, edges[1::2]  # of each contact's samples
    loaded = np.array(
        [fr[a : b + 1].max() >= STANCE_LOAD_BW for a, b in zip(first, last, strict=True)]
    )
    if not loaded.any():
        raise NotAWalkError(
            f"the right vertical GRF never reaches {STANCE_LOAD_BW:g} BW: the foot never lands"
        )
    onset = _crossings(tr, fr, first[loaded] - 1, threshold_bw)
    end = _crossings(tr, fr, last[loaded], threshold_bw)
    shift = ts[0] + (onset - ts[0]) % period - onset
    spells = np.stack([onset + shift, end + shift], axis=1)
    return spells[np.argsort(spells[:, 0], kind="stable")]


def heel_strike_time(
    time: npt.ArrayLike, grf_vertical_bw: npt.ArrayLike, threshold_bw: float = DEFAULT_THRESHOLD_BW
) -> float:
    """Time of right heel strike in a periodic cycle [s].

    The onset of the stance (:func:`stance_spells`) that follows the longest time out of
    stance (the swing phase; a bounce after touchdown gives a shorter one, a graze by the
    swing foot does not interrupt it).

    Parameters
    ----------
    time : (N,) sample times of one cycle, last sample one period after the first [s].
    grf_vertical_bw : (N,) vertical GRF of the foot [BW].
    threshold_bw : contact threshold, in (0, :data:`STANCE_LOAD_BW`) [BW].

    Returns
    -------
    float
        In [time[0], time[-1]).
    """
    spells = stance_spells(time, grf_vertical_bw, threshold_bw)
    t = np.asarray(time, dtype=np.float64)
    previous_end = np.roll(spells[:, 1], 1)
    previous_end[0] -= float(t[-1] - t[0])
    swing = spells[:, 0] - previous_end
    return float(spells[int(np.argmax(swing)), 0])  # ties: the earliest, argmax keeps the first


def resample_periodic(
    time: npt.ArrayLike, values: npt.ArrayLike, t_start: float, grid_percent: npt.ArrayLike
) -> FloatArray:
    """Values of a periodic cycle at ``t_start + grid/100 · period`` (linear interpolation).

    Parameters
    ----------
    time : (N,) one cycle, last sample one period after the first [s].
    values : (N,) or (N, k) samples (the last one is not used: it repeats the first).
    t_start : the instant that becomes 0 % [s].
    grid_percent : (M,) percent of the cycle.

    Returns
    -------
    ndarray
        (M,) or (M, k).
    """
    t = np.asarray(time, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    ts, period = _periodic_samples(t)
    tq = t_start + np.asarray(grid_percent, dtype=np.float64) / 100.0 * period
    if v.ndim == 1:
        return np.interp(tq, ts, v[:-1], period=period)
    columns = [np.interp(tq, ts, v[:-1, k], period=period) for k in range(v.shape[1])]
    return np.stack(columns, axis=1)


@dataclass(frozen=True)
class GaitDescriptors:
    """Spatio-temporal descriptors of a full cycle.

    Attributes
    ----------
    speed_m_s : stride length ÷ stride duration [m/s].
    stride_length_m : pelvis_tx advance over the cycle [m].
    stride_duration_s : [s].
    stance_fraction : fraction of the cycle the right foot is in stance
        (:func:`stance_spells`: GRF ≥ the threshold, grazes excluded).
    heel_strike_time_s : right heel strike [s].
    """

    speed_m_s: float
    stride_length_m: float
    stride_duration_s: float
    stance_fraction: float
    heel_strike_time_s: float


def gait_descriptors(
    cycle: GaitCycle, threshold_bw: float = DEFAULT_THRESHOLD_BW, gravity: float = STANDARD_GRAVITY
) -> GaitDescriptors:
    """Speed, stride length and duration, stance fraction of a full cycle."""
    _require_full(cycle)
    ix = cycle.coordinate_index(TRANSLATION)
    length = float(cycle.coordinates[-1, ix] - cycle.coordinates[0, ix])
    duration = cycle.duration_s
    fy = cycle.grf_right[:, 1] / (cycle.body_mass_kg * gravity)
    spells = stance_spells(cycle.time, fy, threshold_bw)
    return GaitDescriptors(
        speed_m_s=length / duration,
        stride_length_m=length,
        stride_duration_s=duration,
        stance_fraction=float(np.sum(spells[:, 1] - spells[:, 0])) / duration,
        heel_strike_time_s=heel_strike_time(cycle.time, fy, threshold_bw),
    )


def _require_full(cycle: GaitCycle) -> None:
    if cycle.half_cycle:
        raise ValueError("a half cycle: assemble the full cycle first (assemble_full_cycle)")
