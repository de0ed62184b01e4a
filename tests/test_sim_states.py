"""The typed per-step states: construction is by keyword and complete, and the step result
carries the same values as before the states were introduced (a golden case)."""
from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from hev_sim.model.maps import NUMPY_OPS
from hev_sim.model.operating_point import drive_from_command, project_battery
from hev_sim.model.powertrain import Powertrain
from hev_sim.model.states import (FLAT_FIELDS, BatteryState, BodyState, EngineState, MachineState,
                                  OperatingPoint, RingDemand, StepResult, WheelDemand)
from hev_sim.nodes.core import EnergyRecord

GOLDEN = Path(__file__).parent / "data" / "step_result_golden.json"

STATE_TYPES = (WheelDemand, RingDemand, BatteryState, EngineState, MachineState, BodyState)


def _values(cls) -> dict:
    return {f.name: float(i) for i, f in enumerate(fields(cls))}


@pytest.mark.parametrize("cls", STATE_TYPES, ids=lambda c: c.__name__)
def test_a_state_rejects_a_missing_an_extra_and_a_positional_field(cls):
    ok = _values(cls)
    assert cls(**ok) == cls(**ok)
    missing = dict(ok)
    missing.pop(next(iter(ok)))
    with pytest.raises(TypeError):
        cls(**missing)
    with pytest.raises(TypeError):
        cls(**ok, power_extra_w=1.0)
    with pytest.raises(TypeError):
        cls(*ok.values())                      # keyword-only: no silent positional mislabel
    with pytest.raises(AttributeError):
        cls(**ok).speed_typo_rad_s = 1.0       # slotted: no stray attributes


def test_a_swapped_component_is_caught_by_name():
    eng = EngineState(**_values(EngineState))
    mg = MachineState(**_values(MachineState))
    with pytest.raises(TypeError):
        StepResult(engine=eng, mg1=mg, mg2=mg, battery=BatteryState(**_values(BatteryState)),
                   body=BodyState(**_values(BodyState)), limit_flags=0)   # power_bus_demand_w missing
    with pytest.raises(TypeError):
        EnergyRecord(step=0, t_s=0.0)


def test_step_result_equals_the_values_before_the_typed_states():
    golden = json.loads(GOLDEN.read_text())
    r = Powertrain().step(**{k: np.array(v) for k, v in golden["inputs"].items()})
    assert set(FLAT_FIELDS) == set(golden["result"])
    for name, path in FLAT_FIELDS.items():
        obj = r
        for part in path.split("."):
            obj = getattr(obj, part)
        assert obj is getattr(r, name), name          # the flat name reads the component field
        np.testing.assert_allclose(obj, golden["result"][name], rtol=1e-12, atol=1e-9, err_msg=name)
    assert r.engine.on.dtype == bool and r.limit_flags.dtype == np.int64
    assert r.limit_flags[1] and r.limit_flags[2]      # the case hits engine and battery limits


def test_every_component_field_has_a_flat_name():
    paths = set(FLAT_FIELDS.values())
    parts = {"engine": EngineState, "mg1": MachineState, "mg2": MachineState,
             "battery": BatteryState, "body": BodyState}
    assert set(parts) | {"limit_flags", "power_bus_demand_w"} == {f.name for f in fields(StepResult)}
    for part, cls in parts.items():
        assert {f"{part}.{f.name}" for f in fields(cls)} <= paths, part


def test_the_operating_point_keeps_its_ring_side_through_the_projection():
    pt = Powertrain()
    soc = np.array([0.45, 0.79])
    op = drive_from_command(NUMPY_OPS, pt._parts, np.array([30.0, 15.0]), np.array([1.5, -2.0]),
                            np.array([80e3, 0.0]), 0.0)
    assert isinstance(op, OperatingPoint) and op.wheel is not None
    out = project_battery(NUMPY_OPS, pt._parts, op, soc, 1.0)
    assert out.ring is op.ring and out.wheel is op.wheel
    lim = pt.battery.power_limits(NUMPY_OPS, soc, 1.0)
    assert np.all(out.power_bus_w <= lim.power_max_w + 1e-6)
    assert np.all(out.power_bus_w >= lim.power_min_w - 1e-6)
