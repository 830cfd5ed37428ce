"""``gaittune model import``: a planar OpenSim model to the project's model file.

OpenSim reads the ``.osim`` file (in its own process, :mod:`solver.opensim_oracle`); this
module merges welded bodies, fits the muscle paths and writes the JSON model file.

Muscle paths (with OpenSim's conditional and moving path points) become polynomials of the
joint angles they cross, fitted by least squares to OpenSim's muscle–tendon lengths and
moment arms together, over a grid of the coordinates' working ranges — the practice of
PredSim (Falisse et al. 2019, J R Soc Interface 16:20190402). The moment arms of the model
are the exact derivatives of the fitted length, ``r = −∂l_MT/∂q``, as in OpenSim.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from solver.model import (
    ContactSphere,
    Coordinate,
    CoordinateActuator,
    CoordinateSpring,
    KneeLimit,
    Model,
    Muscle,
    PathFit,
    Point,
    Segment,
    save_model,
)
from solver.opensim_oracle.client import run_oracle
from solver.sides import base_name

# Working ranges of walking [rad] for the path fits and the check's random states; the
# solver's bounds. Wide enough for gait (Schwartz et al. 2008 means ± 3 SD lie inside);
# the knee stops at 80° flexion, before the conditional path points of rect_fem and vasti
# (active beyond 81–84°) switch on, so the fitted length stays smooth where gait lives.
# No muscle crosses the pelvis's planar joint, so its tilt has no fit to stay inside:
# ±60°, where ±0.6 rad pinned an optimum that leaned forward (muscle_activity alone).
WORKING_RANGES = {
    "pelvis_tilt": (math.radians(-60), math.radians(60)),
    "pelvis_tx": (-1.0, 1.0),
    "pelvis_ty": (0.75, 1.05),
    "hip_flexion": (math.radians(-40), math.radians(70)),
    "knee_angle": (math.radians(-80), math.radians(10)),
    "ankle_angle": (math.radians(-40), math.radians(30)),
    "lumbar": (math.radians(-30), math.radians(30)),
}

# Fit acceptance: half of the check's tolerances, so a fit that passes here passes there.
FIT_TOLERANCE = {"length_rms": 0.25e-3, "length_max": 1.0e-3, "arm_rms": 0.5e-3, "arm_max": 1.5e-3}
MAX_DEGREE = 9
# Grid points per crossed coordinate.
GRID_POINTS = 31

HEAD = Point(
    segment="torso",
    location=(0.0, 0.61),
    source=(
        "Head centre of mass, not in the .osim file: 0.61 m above the lumbar joint on the "
        "torso's y axis. Stature 1.74 m (gait2392's 1.80 m scaled by this model's 0.966) "
        "with the head centre at 93 % of stature in standing (de Leva 1996, J Biomech "
        "29:1223–1230), minus the lumbar joint's height (1.01 m) in the model standing."
    ),
)

KNEE_LIMIT = KneeLimit(
    angle=math.radians(5.0),
    stiffness=2.0 * 180.0 / math.pi,
    damping=0.2 * 180.0 / math.pi,
    smoothing=math.radians(1.0),
    source=(
        "Veerkamp et al. 2021 J Biomech §2.2: active below 5° knee flexion (Markolf et al. "
        "1990), 2 N·m/deg and 0.2 N·m·s/deg; the 1° smoothing width is the project's choice."
    ),
)


@dataclass(frozen=True)
class _Frame:
    """Pose of a welded body in the segment it is merged into."""

    segment: str
    angle: float
    origin: np.ndarray

    def point(self, r: Any) -> np.ndarray:
        c, s = math.cos(self.angle), math.sin(self.angle)
        v = np.asarray(r, dtype=float)
        p: np.ndarray = self.origin + np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])
        return p


def _rot(angle: float, r: np.ndarray) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * r[0] - s * r[1], s * r[0] + c * r[1]])


def lock_joints(joints: list[dict[str, Any]], locked: tuple[str, ...]) -> list[dict[str, Any]]:
    """The joints with each locked coordinate's pin joint made a weld at angle 0 (the
    coordinate's default in ``2D_gait.osim``), so that its child body merges into its
    parent: a model with fewer degrees of freedom, not one held by bounds.

    Raises
    ------
    ValueError
        A locked name that is not the coordinate of a pin joint.
    """
    pins = {j["coordinates"][0]: j["name"] for j in joints if j["kind"] == "PinJoint"}
    unknown = [name for name in locked if name not in pins]
    if unknown:
        raise ValueError(
            f"cannot lock {', '.join(unknown)}: only pin joints' coordinates can be locked "
            f"({', '.join(sorted(pins))})"
        )
    return [
        {**j, "kind": "WeldJoint", "coordinates": []}
        if j["kind"] == "PinJoint" and j["coordinates"][0] in locked
        else j
        for j in joints
    ]


def merge_segments(
    bodies: list[dict[str, Any]], joints: list[dict[str, Any]]
) -> tuple[list[Segment], dict[str, _Frame]]:
    """Segments of the planar tree, with bodies on weld joints merged into their parents.

    Returns the segments in topological order and, for every OpenSim body, its frame in
    the segment that carries it (identity for bodies that are segments themselves).
    """
    by_child = {j["child"]: j for j in joints}
    body = {b["name"]: b for b in bodies}
    missing = [b for b in body if b not in by_child]
    if missing:
        raise ValueError(f"bodies without a joint: {missing}")
    frames: dict[str, _Frame] = {}

    def frame_of(name: str) -> _Frame:
        if name in frames:
            return frames[name]
        j = by_child[name]
        if j["kind"] != "WeldJoint":
            frames[name] = _Frame(name, 0.0, np.zeros(2))
        else:
            pf = frame_of(j["parent"])
            angle_in_parent = j["orientation_in_parent"] - j["orientation_in_child"]
            origin = np.asarray(j["location_in_parent"]) - _rot(
                angle_in_parent, np.asarray(j["location_in_child"])
            )
            frames[name] = _Frame(pf.segment, pf.angle + angle_in_parent, pf.point(origin))
        return frames[name]

    for name in body:
        frame_of(name)
    roots = [j for j in joints if j["parent"] == "ground"]
    if len(roots) != 1 or roots[0]["kind"] != "PlanarJoint":
        raise ValueError("the model needs exactly one PlanarJoint to ground (the pelvis)")

    order: list[str] = []

    def visit(name: str) -> None:
        order.append(name)
        for j in joints:
            if j["parent"] == name and j["kind"] != "WeldJoint":
                visit(j["child"])
            elif j["parent"] == name:
                visit_weld(j["child"])

    def visit_weld(name: str) -> None:
        for j in joints:
            if j["parent"] == name:
                (visit if j["kind"] != "WeldJoint" else visit_weld)(j["child"])

    visit(roots[0]["child"])
    segments = []
    for name in order:
        parts = [b for b in body if frames[b].segment == name]
        mass = sum(body[b]["mass"] for b in parts)
        coms = {b: frames[b].point(body[b]["com"]) for b in parts}
        com = np.sum([body[b]["mass"] * coms[b] for b in parts], axis=0) / mass
        inertia = sum(
            body[b]["inertia_z"] + body[b]["mass"] * float(np.sum((coms[b] - com) ** 2))
            for b in parts
        )
        j = by_child[name]
        parent_frame = (
            frames[j["parent"]] if j["parent"] != "ground" else _Frame("ground", 0.0, np.zeros(2))
        )
        joint_at = parent_frame.point(j["location_in_parent"])
        segments.append(
            Segment(
                name=name,
                mass=float(mass),
                com=(float(com[0]), float(com[1])),
                inertia_z=float(inertia),
                parent=None if j["parent"] == "ground" else parent_frame.segment,
                joint=j["name"],
                coordinates=tuple(j["coordinates"]),
                location_in_parent=(float(joint_at[0]), float(joint_at[1])),
                location_in_child=(
                    float(j["location_in_child"][0]),
                    float(j["location_in_child"][1]),
                ),
                orientation_in_parent=float(parent_frame.angle + j["orientation_in_parent"]),
                orientation_in_child=float(j["orientation_in_child"]),
            )
        )
    return segments, frames


def working_range(name: str, osim_range: tuple[float, float]) -> tuple[float, float]:
    """The working range of a coordinate: the gait range by name, clipped to the .osim range."""
    lo, hi = WORKING_RANGES.get(base_name(name), osim_range)
    return (max(lo, osim_range[0]), min(hi, osim_range[1]))


def monomial_exponents(n_vars: int, degree: int) -> list[tuple[int, ...]]:
    """All exponent tuples of total degree ≤ ``degree`` in ``n_vars`` variables."""
    return [e for e in itertools.product(range(degree + 1), repeat=n_vars) if sum(e) <= degree]


def polynomial_design(
    q: np.ndarray, exponents: list[tuple[int, ...]]
) -> tuple[np.ndarray, np.ndarray]:
    """Design matrices of l = Σ c_k Π q_j^e_kj [n × K] and of ∂l/∂q_j [k × n × K]."""
    n, k = q.shape
    value = np.ones((n, len(exponents)))
    deriv = np.ones((k, n, len(exponents)))
    for t, e in enumerate(exponents):
        for j in range(k):
            value[:, t] *= q[:, j] ** e[j]
            for i in range(k):
                if i == j:
                    deriv[i, :, t] *= e[j] * q[:, j] ** (e[j] - 1) if e[j] > 0 else 0.0
                else:
                    deriv[i, :, t] *= q[:, j] ** e[j]
    return value, deriv


def fit_path(
    coordinates: tuple[str, ...], q: np.ndarray, length: np.ndarray, moment_arm: np.ndarray
) -> PathFit:
    """Lowest-degree polynomial that meets :data:`FIT_TOLERANCE` (else the best one found).

    Lengths and moment arms are fitted together (moment arm = −∂l/∂q), each row weighted
    by the inverse of its tolerance so that both matter equally.
    """
    best: PathFit | None = None
    for degree in range(2, MAX_DEGREE + 1):
        exps = monomial_exponents(q.shape[1], degree)
        value, deriv = polynomial_design(q, exps)
        a = np.vstack(
            [value / FIT_TOLERANCE["length_rms"], *(-d / FIT_TOLERANCE["arm_rms"] for d in deriv)]
        )
        b = np.concatenate(
            [
                length / FIT_TOLERANCE["length_rms"],
                *(moment_arm[:, j] / FIT_TOLERANCE["arm_rms"] for j in range(q.shape[1])),
            ]
        )
        coef, *_ = np.linalg.lstsq(a, b, rcond=None)
        len_err = value @ coef - length
        arm_err = np.stack([-(d @ coef) for d in deriv], axis=1) - moment_arm
        fit = PathFit(
            coordinates=coordinates,
            exponents=tuple(exps),
            coefficients=tuple(float(c) for c in coef),
            length_rms=float(np.sqrt(np.mean(len_err**2))),
            length_max=float(np.abs(len_err).max()),
            moment_arm_rms=float(np.sqrt(np.mean(arm_err**2))),
            moment_arm_max=float(np.abs(arm_err).max()),
        )
        if best is None or _fit_score(fit) < _fit_score(best):
            best = fit
        if _fit_ok(fit):
            return fit
    assert best is not None
    return best


def _fit_score(f: PathFit) -> float:
    return max(
        f.length_rms / FIT_TOLERANCE["length_rms"],
        f.length_max / FIT_TOLERANCE["length_max"],
        f.moment_arm_rms / FIT_TOLERANCE["arm_rms"],
        f.moment_arm_max / FIT_TOLERANCE["arm_max"],
    )


def _fit_ok(f: PathFit) -> bool:
    return _fit_score(f) <= 1.0


#: An OpenSim model file is XML whose root element is this (within its first KiB).
OSIM_ROOT = "<OpenSimDocument"


def check_osim_file(path: Path) -> None:
    """Refuse, in one line, a path that is not an OpenSim model file, before OpenSim's
    own process reads it (whose failure is a C++ traceback).

    Raises
    ------
    ValueError
        Missing, a folder, unreadable, or without an ``<OpenSimDocument>`` root.
    """
    if not path.exists():
        raise ValueError(f"OpenSim model not found: {path}")
    if not path.is_file():
        raise ValueError(f"{path} is a folder, not an OpenSim model file")
    try:
        head = path.read_bytes()[:1024].decode("utf-8", errors="replace")
    except OSError as exc:
        raise ValueError(f"OpenSim model {path} cannot be read ({exc.strerror})") from None
    if OSIM_ROOT not in head:
        raise ValueError(
            f"{path} is not an OpenSim model (.osim XML with an <OpenSimDocument> root)"
        )


def import_model(
    osim_path: str | Path, grid: int | None = None, locked: tuple[str, ...] = ()
) -> Model:
    """Read a planar OpenSim model and return the project's :class:`Model`.

    Parameters
    ----------
    osim_path : the ``.osim`` file.
    grid : grid points per crossed coordinate in the path fits (default
        :data:`GRID_POINTS`).
    locked : pin-joint coordinates to lock at 0 (:func:`lock_joints`), e.g. ``lumbar``
        for the 9-degree-of-freedom model of Veerkamp et al. 2021 (J Biomech, §2.2).

    Raises
    ------
    ValueError
        Naming the first unsupported feature (a 3-D joint, an unknown force, a missing
        muscle parameter, a muscle path the polynomial cannot follow), or a coordinate
        that cannot be locked.
    """
    osim_path = Path(osim_path)
    check_osim_file(osim_path)
    desc = json.loads(str(run_oracle("describe", {"osim": str(osim_path.resolve())})["json"]))
    segments, frames = merge_segments(desc["bodies"], lock_joints(desc["joints"], locked))
    desc["coordinates"] = [c for c in desc["coordinates"] if c["name"] not in locked]
    desc["actuators"] = [a for a in desc["actuators"] if a["coordinate"] not in locked]
    coords = tuple(
        Coordinate(
            name=c["name"],
            kind=c["kind"],
            range=(c["range"][0], c["range"][1]),
            working_range=working_range(c["name"], (c["range"][0], c["range"][1])),
        )
        for c in desc["coordinates"]
    )
    names = [c.name for c in coords]
    root = next(s for s in segments if s.parent is None)
    candidates = [n for n in names if n not in root.coordinates]
    muscles_desc = desc["muscles"]
    samples = run_oracle(
        "path_samples",
        {
            "osim": str(osim_path.resolve()),
            "coordinates": names,
            "working_ranges": [list(c.working_range) for c in coords],
            "candidates": candidates,
            "grid": grid or GRID_POINTS,
            "neutral": [0.0] * len(names),
            "muscles": [m["name"] for m in muscles_desc],
        },
    )
    muscles = []
    for m in muscles_desc:
        crossed = tuple(names[i] for i in samples[f"{m['name']}__crossed"])
        if not crossed:
            raise ValueError(f"muscle {m['name']!r} crosses no coordinate")
        fit = fit_path(
            crossed,
            samples[f"{m['name']}__q"],
            samples[f"{m['name']}__length"],
            samples[f"{m['name']}__moment_arm"],
        )
        if _fit_score(fit) > 2.0:
            raise ValueError(
                f"muscle {m['name']!r}: the polynomial path fit misses OpenSim's path "
                f"(length RMS {fit.length_rms * 1e3:.2f} mm, max {fit.length_max * 1e3:.2f} mm; "
                f"moment arm RMS {fit.moment_arm_rms * 1e3:.2f} mm, max "
                f"{fit.moment_arm_max * 1e3:.2f} mm): a wrap object or conditional path point "
                "it cannot capture in the working range"
            )
        muscles.append(Muscle(**m, path=fit))
    contacts = []
    for c in desc["contacts"]:
        frame = frames[c["segment"]]
        loc = frame.point(c["location"])
        contacts.append(
            ContactSphere(
                **{**c, "segment": frame.segment, "location": (float(loc[0]), float(loc[1]))}
            )
        )
    actuators = tuple(CoordinateActuator(**a) for a in desc["actuators"])
    springs = tuple(CoordinateSpring(**k) for k in desc["springs"] if k["coordinate"] in names)
    merged = sorted({b for b, f in frames.items() if f.segment != b})
    head_frame = frames[HEAD.segment]
    head_at = head_frame.point(HEAD.location)
    head = Point(
        segment=head_frame.segment,
        location=(float(head_at[0]), float(head_at[1])),
        source=HEAD.source,
    )
    return Model(
        name=desc["name"],
        source=f"imported from {osim_path.name} by gaittune model import",
        gravity=(desc["gravity"][0], desc["gravity"][1]),
        coordinates=coords,
        segments=tuple(segments),
        muscles=tuple(muscles),
        contacts=tuple(contacts),
        actuators=actuators,
        head=head,
        knee_limit=KNEE_LIMIT,
        springs=springs,
        notes=(
            f"welded bodies merged into their parents: {', '.join(merged)}",
            *(
                [
                    f"locked at 0 rad (their joints welded, their actuators dropped): "
                    f"{', '.join(locked)}"
                ]
                if locked
                else []
            ),
            "muscle paths: polynomial fits to OpenSim lengths and moment arms over the "
            "coordinates' working ranges; errors stored with each fit",
        ),
    )


def cli_import(args: argparse.Namespace) -> int:
    model = import_model(args.osim, args.grid, tuple(args.lock))
    out = Path(args.output) if args.output else Path(args.osim).with_suffix(".json")
    save_model(model, out)
    worst = max(model.muscles, key=lambda m: _fit_score(m.path))
    print(
        f"wrote {out}: {len(model.segments)} segments, {len(model.coordinates)} coordinates, "
        f"{len(model.muscles)} muscles, {len(model.contacts)} contacts, mass {model.mass:.2f} kg"
    )
    for m in model.muscles:
        p = m.path
        print(
            f"  {m.name:<14} {','.join(p.coordinates):<30} terms {len(p.coefficients):3d}  "
            f"l_MT rms {p.length_rms * 1e3:.3f} max {p.length_max * 1e3:.3f} mm  "
            f"r rms {p.moment_arm_rms * 1e3:.3f} max {p.moment_arm_max * 1e3:.3f} mm"
        )
    print(f"  worst fit: {worst.name}")
    return 0
