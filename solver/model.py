"""The project's planar musculoskeletal model: plain data, loaded without OpenSim.

The model file (JSON) is written by :mod:`solver.importer` from an OpenSim ``.osim`` file;
the default one, :data:`DEFAULT_MODEL_PATH`, comes from OpenSim's ``2D_gait.osim``
(gait10dof18musc with a fixed knee axis, Moco's example2DWalking).

All lengths are in metres, angles in radians, masses in kilograms, forces in newtons.
Planar: x anterior, y up, rotations about z (counter-clockwise positive).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TypeVar

DEFAULT_MODEL_PATH = Path(__file__).parent / "models" / "gait2d.json"
#: The built-in models by name (see ``solver/models/README.md``): OpenSim's planar gait
#: model, the same with its lumbar joint locked (the 9 degrees of freedom of Veerkamp et
#: al. 2021, J Biomech), the same with toe joints (``studies/derive_toe_model.py``), the
#: same with compliant Achilles tendons (``studies/derive_achilles_model.py``) and that one
#: with its lumbar joint locked (the nearest to Veerkamp et al.'s model).
BUILTIN_MODELS = {
    "gait2d": DEFAULT_MODEL_PATH,
    "gait2d_locked_lumbar": DEFAULT_MODEL_PATH.with_name("gait2d_locked_lumbar.json"),
    "gait2d_toes": DEFAULT_MODEL_PATH.with_name("gait2d_toes.json"),
    "gait2d_achilles": DEFAULT_MODEL_PATH.with_name("gait2d_achilles.json"),
    "gait2d_achilles_locked_lumbar": DEFAULT_MODEL_PATH.with_name(
        "gait2d_achilles_locked_lumbar.json"
    ),
}


def model_file(name_or_path: str) -> Path:
    """A built-in model's file by name (:data:`BUILTIN_MODELS`), or a model file's path.

    Raises
    ------
    ValueError
        Neither a built-in name nor an existing file.
    """
    if name_or_path in BUILTIN_MODELS:
        return BUILTIN_MODELS[name_or_path]
    path = Path(name_or_path)
    if not path.is_file():
        raise ValueError(
            f"model {name_or_path!r} is neither a built-in model "
            f"({', '.join(BUILTIN_MODELS)}) nor a model file"
        )
    return path


FORMAT_VERSION = 1


@dataclass(frozen=True)
class Coordinate:
    """A generalised coordinate.

    Attributes
    ----------
    name : OpenSim coordinate name.
    kind : ``"rotational"`` [rad] or ``"translational"`` [m].
    range : (min, max) from the ``.osim`` file.
    working_range : (min, max) over which muscle paths are fitted.
    """

    name: str
    kind: str
    range: tuple[float, float]
    working_range: tuple[float, float]


@dataclass(frozen=True)
class Segment:
    """A rigid body and the joint that connects it to its parent.

    The root segment (pelvis) hangs on a planar joint (``coordinates`` = tilt, tx, ty:
    origin at (tx, ty) in ground, rotated by tilt); every other segment hangs on a pin
    joint about z (one coordinate) or a weld (none).

    Attributes
    ----------
    mass : [kg].
    com : centre of mass in the segment frame [m].
    inertia_z : moment of inertia about z through the centre of mass [kg·m²].
    parent : parent segment name, ``None`` for the root.
    joint : joint name in the ``.osim`` file.
    coordinates : names of the joint's coordinates (0, 1 or 3).
    location_in_parent : joint centre in the parent frame [m].
    location_in_child : joint centre in this segment's frame [m].
    orientation_in_parent : z-rotation of the joint frame in the parent [rad].
    orientation_in_child : z-rotation of the joint frame in this segment [rad].
    """

    name: str
    mass: float
    com: tuple[float, float]
    inertia_z: float
    parent: str | None
    joint: str
    coordinates: tuple[str, ...]
    location_in_parent: tuple[float, float]
    location_in_child: tuple[float, float]
    orientation_in_parent: float = 0.0
    orientation_in_child: float = 0.0


@dataclass(frozen=True)
class PathFit:
    """Polynomial fit of a muscle–tendon length in the coordinates it crosses.

    ``l_MT(q) = Σ_k c_k Π_j q_j^{e_kj}`` with ``q`` in [rad]; moment arms are
    ``r_j = −∂l_MT/∂q_j`` of the same polynomial (the PredSim practice, fitted to lengths
    and moment arms together).

    Attributes
    ----------
    coordinates : names of the coordinates crossed.
    exponents : one tuple of exponents per term.
    coefficients : one coefficient per term [m / rad^Σe].
    length_rms, length_max : fit error of l_MT over the fit grid [m].
    moment_arm_rms, moment_arm_max : fit error of the moment arms over the grid [m].
    """

    coordinates: tuple[str, ...]
    exponents: tuple[tuple[int, ...], ...]
    coefficients: tuple[float, ...]
    length_rms: float
    length_max: float
    moment_arm_rms: float
    moment_arm_max: float


@dataclass(frozen=True)
class Muscle:
    """A DeGroote–Fregly 2016 muscle (OpenSim ``DeGrooteFregly2016Muscle`` properties).

    Attributes
    ----------
    max_isometric_force : [N].
    optimal_fiber_length : [m].
    tendon_slack_length : [m].
    pennation_angle_at_optimal : [rad].
    max_contraction_velocity : [optimal fibre lengths / s].
    activation_time_constant, deactivation_time_constant : [s].
    fiber_damping : linear fibre damping coefficient [-].
    passive_fiber_strain_at_one_norm_force : [-].
    active_force_width_scale : [-].
    tendon_strain_at_one_norm_force : [-].
    activation_dynamics_smoothing : smoothing of the activation/deactivation switch [-].
    ignore_tendon_compliance : rigid tendon when true.
    ignore_passive_fiber_force : passive fibre force is zero when true.
    min_control, max_control : excitation bounds [-].
    path : polynomial path fit.
    """

    name: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle_at_optimal: float
    max_contraction_velocity: float
    activation_time_constant: float
    deactivation_time_constant: float
    fiber_damping: float
    passive_fiber_strain_at_one_norm_force: float
    active_force_width_scale: float
    tendon_strain_at_one_norm_force: float
    activation_dynamics_smoothing: float
    ignore_tendon_compliance: bool
    ignore_passive_fiber_force: bool
    min_control: float
    max_control: float
    path: PathFit


@dataclass(frozen=True)
class ContactSphere:
    """A ``SmoothSphereHalfSpaceForce`` between a sphere on a segment and the ground.

    The ground half-space is the plane y = 0 with its normal +y (the ``.osim`` floor).

    Attributes
    ----------
    segment : segment carrying the sphere.
    location : sphere centre in the segment frame [m].
    radius : [m].
    stiffness : [N/m²] (plain strain modulus, as OpenSim names it).
    dissipation : [s/m].
    static_friction, dynamic_friction, viscous_friction : [-], [-], [s/m].
    transition_velocity : [m/s].
    constant_contact_force : [N] force kept at zero penetration so derivatives never vanish.
    hertz_smoothing, hunt_crossley_smoothing : tanh smoothing constants [1/m], [1/m/s].
    """

    name: str
    segment: str
    location: tuple[float, float]
    radius: float
    stiffness: float
    dissipation: float
    static_friction: float
    dynamic_friction: float
    viscous_friction: float
    transition_velocity: float
    constant_contact_force: float
    hertz_smoothing: float
    hunt_crossley_smoothing: float


@dataclass(frozen=True)
class CoordinateActuator:
    """An ideal torque (or force) actuator: ``τ = optimal_force · control``."""

    name: str
    coordinate: str
    optimal_force: float
    min_control: float
    max_control: float


@dataclass(frozen=True)
class CoordinateSpring:
    """A passive linear spring–damper on a coordinate, OpenSim's ``SpringGeneralizedForce``:
    ``τ = −stiffness · (q − rest_angle) − viscosity · q̇``.

    ``stiffness`` [N·m/rad], ``rest_angle`` [rad], ``viscosity`` [N·m·s/rad].
    """

    name: str
    coordinate: str
    stiffness: float
    rest_angle: float
    viscosity: float


@dataclass(frozen=True)
class Point:
    """A point fixed on a segment, with the source of its location."""

    segment: str
    location: tuple[float, float]
    source: str


@dataclass(frozen=True)
class KneeLimit:
    """Knee limit torque (Veerkamp et al. 2021, §2.2), what ``knee_ligament`` penalises.

    Active when the knee flexion is below ``angle`` [rad]; ``stiffness`` [N·m/rad],
    ``damping`` [N·m·s/rad]; ``smoothing`` [rad] is the width of the smooth switch.
    """

    angle: float
    stiffness: float
    damping: float
    smoothing: float
    source: str


@dataclass(frozen=True)
class Model:
    """The whole planar model.

    ``segments`` are in topological order (every parent before its children);
    ``coordinates`` are in the ``.osim`` CoordinateSet order, which is the order of
    ``q`` everywhere in the project.
    """

    name: str
    source: str
    gravity: tuple[float, float]
    coordinates: tuple[Coordinate, ...]
    segments: tuple[Segment, ...]
    muscles: tuple[Muscle, ...]
    contacts: tuple[ContactSphere, ...]
    actuators: tuple[CoordinateActuator, ...]
    head: Point
    knee_limit: KneeLimit
    notes: tuple[str, ...] = field(default=())
    springs: tuple[CoordinateSpring, ...] = field(default=())

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.coordinates)

    @property
    def muscle_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.muscles)

    @property
    def compliant_muscle_names(self) -> tuple[str, ...]:
        """The muscles with a compliant tendon, in the model's order."""
        return tuple(m.name for m in self.muscles if not m.ignore_tendon_compliance)

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return sum(s.mass for s in self.segments)

    def coordinate_index(self, name: str) -> int:
        try:
            return self.coordinate_names.index(name)
        except ValueError:
            raise ValueError(f"unknown coordinate {name!r}") from None

    def segment(self, name: str) -> Segment:
        for s in self.segments:
            if s.name == name:
                return s
        raise ValueError(f"unknown segment {name!r}")


def _tuplify(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuplify(v) for v in value)
    return value


_T = TypeVar("_T")


def _build(cls: type[_T], data: dict[str, Any], nested: dict[str, Any] | None = None) -> _T:
    nested = nested or {}
    kwargs = {}
    for key, value in data.items():
        if key in nested:
            kwargs[key] = nested[key](value)
        else:
            kwargs[key] = _tuplify(value)
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ValueError(
            f"model file: bad {cls.__name__} entry {data.get('name', '')!r}: {exc}"
        ) from exc


def model_from_dict(data: dict[str, Any]) -> Model:
    """Build a :class:`Model` from the dictionary form of the model file."""
    version = data.get("format_version")
    if version != FORMAT_VERSION:
        raise ValueError(f"model file: format_version {version!r}, expected {FORMAT_VERSION}")
    body = {k: v for k, v in data.items() if k != "format_version"}
    return _build(
        Model,
        body,
        {
            "coordinates": lambda xs: tuple(_build(Coordinate, x) for x in xs),
            "segments": lambda xs: tuple(_build(Segment, x) for x in xs),
            "muscles": lambda xs: tuple(
                _build(Muscle, x, {"path": lambda p: _build(PathFit, p)}) for x in xs
            ),
            "contacts": lambda xs: tuple(_build(ContactSphere, x) for x in xs),
            "actuators": lambda xs: tuple(_build(CoordinateActuator, x) for x in xs),
            "head": lambda x: _build(Point, x),
            "knee_limit": lambda x: _build(KneeLimit, x),
            "springs": lambda xs: tuple(_build(CoordinateSpring, x) for x in xs),
        },
    )


def model_to_dict(model: Model) -> dict[str, Any]:
    data = asdict(model)
    if not data["springs"]:
        # Optional parts are left out when absent, so that a model without them writes
        # the same file as before they existed.
        del data["springs"]
    return {"format_version": FORMAT_VERSION, **data}


def load_model(path: str | Path | None = None) -> Model:
    """Load a model file (default: the committed ``gait2d.json``)."""
    path = Path(path) if path is not None else DEFAULT_MODEL_PATH
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"model file not found: {path}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"model file {path} is not valid JSON: {exc}") from None
    return model_from_dict(data)


def model_content_hash(path: str | Path | None = None) -> str:
    """SHA-256 (hex) of a model file's bytes (default: the built-in ``gait2d.json``).

    By content, not by name: a copy elsewhere hashes the same, any edit differently.

    Raises
    ------
    ValueError
        The file does not exist.
    """
    path = Path(path) if path is not None else DEFAULT_MODEL_PATH
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except FileNotFoundError:
        raise ValueError(f"model file not found: {path}") from None


def save_model(model: Model, path: str | Path) -> None:
    Path(path).write_text(json.dumps(model_to_dict(model), indent=1) + "\n")
