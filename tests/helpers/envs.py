"""A transparent stand-in powertrain and a short cycle for the env tests."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from hev_sim.cycles.cycle import Cycle


class FakePowertrain:
    """A transparent stand-in: engine capped at 80 % of max, battery takes the rest, linear SoC."""

    ENGINE_CAP = 0.8
    FUEL_EFF = 0.3

    def __init__(self):
        battery = SimpleNamespace(capacity_ah=5.0, voltage_nom_v=200.0)
        self.params = SimpleNamespace(engine=SimpleNamespace(power_max_w=50e3), battery=battery)
        self.calls = 0

    def step(self, speed_mps, accel_mps2, power_eng_cmd_w, soc, dt_s=1.0):
        self.calls += 1
        v, a = np.asarray(speed_mps, float), np.asarray(accel_mps2, float)
        p_eng = np.minimum(np.asarray(power_eng_cmd_w, float), self.ENGINE_CAP * 50e3)
        p_batt = 1000.0 * a * v + 100.0 * v - p_eng
        soc_next = np.clip(np.asarray(soc, float) - p_batt * dt_s / (5.0 * 3600 * 200.0), 0.0, 1.0)
        zeros = np.zeros_like(v + p_eng)
        return SimpleNamespace(soc_next=soc_next, fuel_g=p_eng * dt_s / (self.FUEL_EFF * 42.6e3),
                               power_batt_w=p_batt, power_eng_w=p_eng, limit_flags=zeros.astype(int),
                               power_unmet_w=zeros)


def short_cycle(name="short", n=6, peak=5.0):
    v = np.concatenate([np.linspace(0, peak, n // 2 + 1), np.linspace(peak, 0, n - n // 2 + 1)[1:]])
    return Cycle(name, 1.0, v)
