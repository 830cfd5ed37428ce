"""Derive ``solver/models/2D_gait_toes.osim``: the planar gait model with a toe joint.

``2D_gait.osim`` welds each foot's toes to its calcaneus and carries the forefoot
contact sphere on the calcaneus, 14 mm ahead of the metatarsophalangeal (mtp) joint.
The derived model frees that joint (issue 11, point 5: push-off):

* each ``mtp_<side>`` WeldJoint becomes a PinJoint about z with the same frames; its
  coordinate ``mtp_angle_<side>`` is positive in toe extension (dorsiflexion), range −30°
  to 60° (the passive mtp torque of Falisse et al. 2019, J R Soc Interface 16:20190402,
  stiffens outside 0–65°);
* the forefoot sphere ``front_<side>`` moves to the toes at the same place, so that at
  ``mtp_angle = 0`` the model is the published one, contact included;
* a linear passive mtp torque, OpenSim's ``SpringGeneralizedForce`` (τ = −k q − c q̇),
  stiffness ``--stiffness`` [N·m/rad] and viscosity ``--viscosity`` [N·m·s/rad]. No muscle
  crosses the joint, as in the published model, so this torque alone holds the toes.
  Falisse, Afschrift & De Groote (2022, PLoS ONE 17:e0256311) model the toes the same
  way, with a linear passive mtp stiffness; the default 25 N·m/rad is the project's
  choice, and ``studies/ankle.py --toe-stiffness`` varies it.

The importer reads the output (``gaittune model import solver/models/2D_gait_toes.osim
--output solver/models/gait2d_toes.json``), and it is the oracle of ``gaittune check
model`` for that model.

    python studies/derive_toe_model.py [--stiffness K] [--viscosity C] [--out PATH]
"""

from __future__ import annotations

import argparse
import math
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SOURCE = ROOT / "solver" / "models" / "2D_gait.osim"
DEFAULT_OUT = ROOT / "solver" / "models" / "2D_gait_toes.osim"
SIDES = ("r", "l")
MTP_RANGE_RAD = (math.radians(-30.0), math.radians(60.0))


def _vector(text: str | None) -> list[float]:
    return [float(v) for v in (text or "").split()]


def _format(values: list[float]) -> str:
    return " ".join(repr(v) for v in values)


def child(parent: ET.Element, tag: str) -> ET.Element:
    found = parent.find(tag)
    if found is None:
        raise ValueError(f"{parent.tag} {parent.get('name')!r} has no <{tag}>")
    return found


def named(root: ET.Element, tag: str, name: str) -> tuple[ET.Element, ET.Element]:
    """The element ``<tag name=name>`` and its parent."""
    for parent in root.iter():
        for child in parent:
            if child.tag == tag and child.get("name") == name:
                return child, parent
    raise ValueError(f"no <{tag} name={name!r}> in the model")


def free_toes(root: ET.Element, stiffness: float, viscosity: float) -> None:
    """Turn the mtp welds into pins, move the forefoot spheres to the toes and add the
    passive mtp springs, in place."""
    components = child(child(root, "Model"), "components")
    for side in SIDES:
        weld, joints = named(root, "WeldJoint", f"mtp_{side}")
        pin = ET.Element("PinJoint", {"name": f"mtp_{side}"})
        pin.extend(list(weld))
        coords = ET.SubElement(pin, "coordinates")
        coord = ET.SubElement(coords, "Coordinate", {"name": f"mtp_angle_{side}"})
        ET.SubElement(coord, "range").text = _format(list(MTP_RANGE_RAD))
        joints.insert(list(joints).index(weld), pin)
        joints.remove(weld)

        offset, _ = named(weld, "PhysicalOffsetFrame", f"calcn_{side}_offset")
        mtp_at = _vector(child(offset, "translation").text)
        sphere, _ = named(root, "ContactSphere", f"front_{side}")
        at = _vector(child(sphere, "location").text)
        child(sphere, "socket_frame").text = f"/bodyset/toes_{side}"
        child(sphere, "location").text = _format([a - b for a, b in zip(at, mtp_at, strict=True)])

        spring = ET.SubElement(
            components, "SpringGeneralizedForce", {"name": f"mtp_passive_{side}"}
        )
        ET.SubElement(spring, "coordinate").text = f"mtp_angle_{side}"
        ET.SubElement(spring, "stiffness").text = repr(stiffness)
        ET.SubElement(spring, "rest_length").text = "0"
        ET.SubElement(spring, "viscosity").text = repr(viscosity)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", type=Path, default=DEFAULT_SOURCE)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--stiffness", type=float, default=25.0, help="N·m/rad")
    parser.add_argument("--viscosity", type=float, default=0.03, help="N·m·s/rad")
    args = parser.parse_args(argv)
    if not (args.stiffness > 0 and args.viscosity >= 0):
        parser.error("--stiffness must be positive and --viscosity non-negative")
    tree = ET.parse(args.source)
    root = tree.getroot()
    free_toes(root, args.stiffness, args.viscosity)
    write_derived(
        tree,
        "toes",
        args.source,
        args.out,
        f"studies/derive_toe_model.py (stiffness {args.stiffness:g} N·m/rad, viscosity "
        f"{args.viscosity:g} N·m·s/rad)",
    )
    return 0


def write_derived(tree: ET.ElementTree, suffix: str, source: Path, out: Path, how: str) -> None:
    """Write a derived model: its name gains ``_suffix``, a header comment says ``how``."""
    root = tree.getroot()
    model = child(root, "Model")
    model.set("name", f"{model.get('name')}_{suffix}")
    ET.indent(tree, space="\t")
    out.write_text(
        f'<?xml version="1.0" encoding="UTF-8" ?>\n<!-- Derived from {source.name} by '
        f"{how}; 2D_gait.osim is opensim-core's, Apache License 2.0 "
        f"-->\n{ET.tostring(root, encoding='unicode')}\n"
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    raise SystemExit(main())
