"""Derive ``solver/models/2D_gait_achilles.osim``: the planar gait model with compliant
Achilles tendons.

``2D_gait.osim`` makes every tendon rigid (``ignore_tendon_compliance``). The model of
Veerkamp et al. (the stepwise cost-function study this project reproduces) used the
Millard equilibrium muscle with compliant tendons: a strain of 4.9 % at the maximum
isometric force for every muscle, and 10 % for the gastrocnemius and soleus (Arnold et al.
2013, J Exp Biol 216:2150; Ong et al. 2019, PLoS Comput Biol 15:e1006993). Those two
tendons store and return the energy of push-off, which a rigid tendon cannot (issue 11,
point 5: the ankle and push-off). The derived model:

* gives ``gastroc_<side>`` and ``soleus_<side>`` compliant tendons
  (``ignore_tendon_compliance`` false) with ``tendon_strain_at_one_norm_force``
  ``--strain`` (default 0.10) and OpenSim's implicit tendon dynamics (the normalised
  tendon force is the state; De Groote et al. 2016, Ann Biomed Eng 44:2922);
* leaves the other tendons rigid: at their 4.9 % strain they stretch at most 16 mm at
  the maximum isometric force (the hamstrings' 0.326 m slack length, the longest), half
  the triceps' strain, and each compliant tendon costs the NLP a state, a control and an
  equilibrium row per point.

The importer reads the output (``gaittune model import solver/models/2D_gait_achilles.osim
--output solver/models/gait2d_achilles.json``).

    python studies/derive_achilles_model.py [--strain E] [--out PATH]
"""

from __future__ import annotations

import argparse
import xml.etree.ElementTree as ET
from pathlib import Path

from derive_toe_model import DEFAULT_SOURCE, ROOT, SIDES, child, named, write_derived

DEFAULT_OUT = ROOT / "solver" / "models" / "2D_gait_achilles.osim"
MUSCLES = ("gastroc", "soleus")


def free_achilles(root: ET.Element, strain: float) -> None:
    """Make the triceps surae's tendons compliant, with ``strain`` at one normalised force."""
    for side in SIDES:
        for muscle in MUSCLES:
            element, _ = named(root, "DeGrooteFregly2016Muscle", f"{muscle}_{side}")
            child(element, "ignore_tendon_compliance").text = "false"
            child(element, "tendon_strain_at_one_norm_force").text = repr(strain)
            mode = element.find("tendon_compliance_dynamics_mode")
            if mode is None:
                mode = ET.SubElement(element, "tendon_compliance_dynamics_mode")
            mode.text = "implicit"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", type=Path, default=DEFAULT_SOURCE)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--strain", type=float, default=0.10, help="tendon strain at F_max")
    args = parser.parse_args(argv)
    if not 0 < args.strain < 0.5:
        parser.error("--strain must be between 0 and 0.5")
    tree = ET.parse(args.source)
    free_achilles(tree.getroot(), args.strain)
    write_derived(
        tree,
        "achilles",
        args.source,
        args.out,
        f"studies/derive_achilles_model.py (triceps surae tendon strain {args.strain:g})",
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
