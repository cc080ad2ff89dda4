"""Parameter dataclasses: documentation, validation, stability guard."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.params import (
    SECTIONS,
    LinkParams,
    MotorParams,
    SimParams,
    TaskParams,
    TendonParams,
    parameter_table,
)

pytestmark = pytest.mark.fast  # make check


@pytest.mark.parametrize("cls", list(SECTIONS.values()))
def test_every_default_has_a_unit_and_a_source(cls):
    for f in dataclasses.fields(cls):
        assert f.metadata.get("unit"), f"{cls.__name__}.{f.name} has no unit"
        assert f.metadata.get("source"), f"{cls.__name__}.{f.name} has no source"
        assert f"`{f.name}`" in parameter_table()


@pytest.mark.parametrize(
    ("cls", "field", "value"),
    [
        (MotorParams, "inertia", 0.0),
        (MotorParams, "inertia", -4e-3),
        (MotorParams, "coulomb", -0.1),
        (MotorParams, "torque_constant", math.inf),
        (TendonParams, "stiffness", math.nan),
        (TendonParams, "drive_radius", 0.0),
        (LinkParams, "inertia", -1.0),
        (SimParams, "substeps", 0),
        (SimParams, "substeps", 2.5),
        (TaskParams, "frequency", -2.0),
        (TendonParams, "pretension", "twenty"),
    ],
)
def test_invalid_values_raise_naming_the_field(cls, field, value):
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{field}"):
        cls(**{field: value})


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        MotorParams().inertia = 1.0  # type: ignore[misc]


def test_min_above_max_raises():
    with pytest.raises(ValueError, match="hold_max"):
        TaskParams(hold_min=1.0, hold_max=0.5)


def test_reference_outside_joint_range_raises():
    with pytest.raises(ValueError, match="joint_limit"):
        EnvConfig(task=TaskParams(amplitude=2.0))


def test_too_few_substeps_for_a_stiff_tendon_raises():
    EnvConfig.from_overrides(tendon={"stiffness": 3.3e5})  # 10x stiffer: still fine at 4
    with pytest.raises(ValueError, match="substeps"):
        EnvConfig.from_overrides(tendon={"stiffness": 3.3e7}, sim={"substeps": 1})
    with pytest.raises(ValueError, match="substeps"):
        EnvConfig.from_overrides(tendon={"path_friction": 50.0, "friction_velocity": 1e-5})


def test_unknown_section_or_field_raises():
    with pytest.raises(ValueError, match="gearbox"):
        EnvConfig.from_overrides(gearbox={})
    with pytest.raises(ValueError, match="stifness"):
        EnvConfig.from_overrides(tendon={"stifness": 1.0})


def test_every_packed_parameter_row_is_read_by_some_kernel():
    """A row of the packed parameter array that no code reads would be silently dead
    (changing it through the params would change nothing): every name in the layout
    must be read outside it (as ``P_NAME``), or be one of the physics rows copied into
    the lanes."""
    import re
    from pathlib import Path

    from tendon_gym.core import layout

    root = Path(layout.__file__).parent
    src = "\n".join(p.read_text() for p in root.glob("*.py") if p.name != "layout.py")
    physics = {layout._P_NAMES[i] for i in layout.PHYSICS_PARAMS}
    dead = [n for n in layout._P_NAMES
            if n not in physics and not re.search(r"\bP_" + n + r"\b", src)]
    assert not dead, f"packed but never read: {dead}"


def test_every_numeric_config_field_reaches_the_packed_row():
    """Changing any numeric field of any section changes the kernels' parameter row: no
    constant is declared in the config and then silently ignored (a field the kernels
    never see, or a derived row whose formula forgot it)."""
    from tendon_gym.core.layout import pack_params
    from tendon_gym.core.params import SECTIONS

    base = EnvConfig()
    p0 = pack_params(base, 2000)
    checked = 0
    for sname, cls in SECTIONS.items():
        sec = getattr(base, sname)
        for f in dataclasses.fields(cls):
            v = getattr(sec, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float):
                continue
            nv = v + 1 if isinstance(v, int) else v * 1.1 + 0.01
            cfg = dataclasses.replace(base, **{sname: dataclasses.replace(sec, **{f.name: nv})})
            assert not np.array_equal(pack_params(cfg, 2000), p0), f"{sname}.{f.name} is dead"
            checked += 1
    assert checked > 50
