"""Normative sets: the built-in files' content and conventions, and user-file validation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tuner.normative import (
    BUILTIN_SETS,
    CATEGORIES,
    CATEGORY_UNITS,
    VARIABLES,
    NormativeSet,
    load_normative,
    read_normative_csv,
)

# Leg length from solver/models/2D_gait.osim (hip joint centre to the floor, default pose):
# knee at y = −0.39690724592144699 in femur, ankle at y = −0.41569482537490499 in tibia,
# calcaneus at y = −0.038339127654237401 in talus, heel sphere centre at
# y = +0.010435842527310599 in calcaneus, radius 0.035.
LEG_LENGTH_M = (
    0.39690724592144699 + 0.41569482537490499 + 0.038339127654237401 - 0.010435842527310599 + 0.035
)
DIMENSIONLESS = {
    "schwartz2008_very_slow": 0.17,
    "schwartz2008_slow": 0.29,
    "schwartz2008_free": 0.43,
    "schwartz2008_fast": 0.56,
    "schwartz2008_very_fast": 0.69,
    "recommended": 0.43,
}


@pytest.mark.parametrize("name", BUILTIN_SETS)
def test_builtin_sets_load(name: str) -> None:
    ns = load_normative(name)
    assert ns.grid.tolist() == [2.0 * i for i in range(51)]
    assert np.all(ns.sd > 0)
    for variable, category, unit in zip(ns.variables, ns.categories, ns.units, strict=True):
        assert VARIABLES[variable] == category
        assert unit == CATEGORY_UNITS[category]
    for k, c in enumerate(ns.categories):
        if c == "excitations":
            assert ns.mean[k].max() == pytest.approx(1.0)
    assert set(ns.categories) == set(CATEGORIES)
    assert any("Schwartz" in n and "J Biomech 41" in n for n in ns.notes)


@pytest.mark.parametrize("name", BUILTIN_SETS)
def test_speed_from_dimensionless_speed(name: str) -> None:
    ns = load_normative(name)
    want = DIMENSIONLESS[name] * math.sqrt(9.81 * LEG_LENGTH_M)
    assert ns.speed_m_s == pytest.approx(want, abs=1e-4)


def test_free_speed_about_1_25() -> None:
    speed = load_normative("schwartz2008_free").speed_m_s
    assert speed is not None and 1.2 < speed < 1.3


def test_recommended_variables() -> None:
    ns = load_normative()
    assert ns.name == "recommended"
    assert set(ns.variables_in("excitations")) == {
        "gluteus_maximus",
        "rectus_femoris",
        "medial_hamstrings",
        "lateral_hamstrings_biceps_femoris",
        "vastus_medialis",
        "vastus_lateralis",
        "gastrocnemius_medialis",
        "soleus",
        "tibialis_anterior",
    }
    assert len(ns.variables) == 21
    assert any("Santuz" in n and "isci.2019.100796" in n for n in ns.notes)


def _at(ns: NormativeSet, variable: str, percent: float) -> float:
    return float(ns.mean[ns.index(variable)][round(percent / 2)])


def _peak_percent(ns: NormativeSet, variable: str) -> float:
    return float(ns.grid[int(np.argmax(ns.mean[ns.index(variable)]))])


def test_clinical_signs_of_the_primary_set() -> None:
    ns = load_normative()
    # Features of normal gait that fix each sign (SOURCES.md of the shared data):
    assert _at(ns, "hip_extension_moment", 2) > 0  # hip extensors active at heel strike
    assert 10 <= _peak_percent(ns, "knee_extension_moment") <= 16
    assert 44 <= _peak_percent(ns, "ankle_plantarflexion_moment") <= 52
    assert 50 <= _peak_percent(ns, "ankle_power") <= 58  # push-off generates power
    assert _at(ns, "grf_anterior_posterior", 10) < 0  # braking in early stance
    assert 65 <= _peak_percent(ns, "knee_flexion") <= 80  # swing knee flexion
    assert _at(ns, "grf_vertical", 80) < 0.02  # swing


def test_speed_groups_are_ordered() -> None:
    speeds = [load_normative(n).speed_m_s for n in BUILTIN_SETS[1:]]
    assert all(s is not None for s in speeds)
    assert speeds == sorted(speeds)  # type: ignore[type-var]


# --------------------------------------------------------------------- user files

HEADER = "source,variable,category,percent_gait_cycle,mean,sd,unit\n"


def _rows(
    variable: str = "knee_flexion",
    category: str = "angles",
    unit: str = "deg",
    grid: list[float] | None = None,
    sd: float = 2.0,
) -> list[str]:
    grid = grid if grid is not None else [0.0, 25.0, 50.0, 75.0, 100.0]
    return [f"me,{variable},{category},{p:g},{10 + p / 10:g},{sd:g},{unit}\n" for p in grid]


def _write(tmp_path: Path, lines: list[str], header: str = HEADER) -> Path:
    path = tmp_path / "user.csv"
    path.write_text("# speed_m_s: 1.1\n" + header + "".join(lines))
    return path


def test_user_file_accepted(tmp_path: Path) -> None:
    path = _write(tmp_path, _rows() + _rows("knee_extension_moment", "moments", "N*m/kg"))
    ns = load_normative(path)
    assert ns.variables == ("knee_flexion", "knee_extension_moment")
    assert ns.units == ("deg", "N·m/kg")
    assert ns.speed_m_s == pytest.approx(1.1)
    assert ns.grid.tolist() == [0.0, 25.0, 50.0, 75.0, 100.0]
    assert ns.mean[0].tolist() == [10.0, 12.5, 15.0, 17.5, 20.0]
    assert str(path) == ns.name
    with pytest.raises(ValueError, match="read-only"):
        ns.mean[0, 0] = 1.0


def test_user_file_without_speed(tmp_path: Path) -> None:
    path = tmp_path / "nospeed.csv"
    path.write_text(HEADER + "".join(_rows()))
    assert load_normative(path).speed_m_s is None


@pytest.mark.parametrize(
    ("lines", "header", "message"),
    [
        (
            _rows(),
            "source,variable,category,percent_gait_cycle,mean,unit\n",
            r"line 2: missing column\(s\) sd",
        ),
        (_rows("knee_varus"), HEADER, r"line 3: unknown variable 'knee_varus'"),
        (_rows(unit="rad"), HEADER, r"line 3: unit 'rad' is not valid for angles"),
        (_rows(category="moments"), HEADER, r"line 3: category 'moments' for knee_flexion"),
        (_rows(grid=[0.0, 50.0, 25.0, 75.0, 100.0]), HEADER, r"line 5: .* does not increase"),
        (_rows(grid=[0.0, 20.0, 50.0, 75.0, 100.0]), HEADER, r"line 4: .* breaks the uniform"),
        (_rows(grid=[0.0, 20.0, 40.0, 60.0, 80.0]), HEADER, r"line 3: .* expected 0–100 %"),
        (_rows(sd=0.0), HEADER, r"line 3: sd 0 of knee_flexion must be > 0"),
        (_rows(sd=-1.0), HEADER, r"line 3: sd -1 of knee_flexion must be > 0"),
        (["me,knee_flexion,angles,0,abc,1,deg\n"], HEADER, r"line 3: mean 'abc' is not a number"),
        (
            _rows() + _rows("hip_flexion", grid=[0.0, 50.0, 100.0]),
            HEADER,
            r"line 8: hip_flexion is on a different grid",
        ),
    ],
)
def test_malformed_user_files_rejected(
    tmp_path: Path, lines: list[str], header: str, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        load_normative(_write(tmp_path, lines, header))


def test_nan_rejected() -> None:
    with pytest.raises(ValueError, match="line 2: sd 'nan' is not finite"):
        read_normative_csv(HEADER + "me,knee_flexion,angles,0,1,nan,deg\n", name="x")


def test_unknown_name_lists_builtins() -> None:
    with pytest.raises(ValueError, match="built-in sets: recommended"):
        load_normative("schwartz2008_medium")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not found"):
        load_normative(tmp_path / "absent.csv")
