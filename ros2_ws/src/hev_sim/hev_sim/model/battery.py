"""Ni-MH traction battery: open-circuit voltage and internal resistance (Rint equivalent circuit).

Terminal power P (positive = discharging, the project convention) and current I (positive =
discharging) satisfy P = Voc·I − R·I², so

    I = (Voc − √(Voc² − 4·R·P)) / (2·R),   R = R_dis(SoC) if P > 0 else R_chg(SoC),

which needs P ≤ Voc²/(4R) (the maximum transferable power). SoC integrates the current with a
charging coulombic efficiency η_c: SoC' = SoC − I·Δt/Q (discharge), SoC − η_c·I·Δt/Q (charge).

Limits **enforced** by :meth:`Battery.power_limits`: discharge/charge power, discharge/charge
current, Voc²/4R, and the SoC window (the current is capped so SoC' stays in [soc_min, soc_max]).

Default tables (project model, no copied data): per-cell OCV
V(s) = v_nom + k_lin·(s − ½) + v_full·exp((s − 1)/s_full) − v_empty·exp(−s/s_empty) times the cell
count, and R(s) = R0·(1 + k_lo·exp(−s/s_r)) (+ a high-SoC rise for charging); see docs/model.md.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hev_sim.configtools import ConfigError
from hev_sim.model.map_csv import load_table_csv
from hev_sim.model.maps import Map1D
from hev_sim.model.states import BatteryLimits, BatteryState

_S_PER_H = 3600.0


@dataclass(frozen=True)
class BatteryParams:
    """Pack ratings, limits and the default OCV/resistance model (Prius Gen-2 Ni-MH class)."""

    capacity_ah: float = field(default=6.5, metadata={"range": (0.01, 1e4)})
    """Nominal capacity Q, Ah (paper Table I: 6.5 Ah)."""
    n_cells: int = field(default=168, metadata={"range": (1, 10000)})
    """Series cells, – (28 modules × 6 cells, 201.6 V nominal)."""
    cell_voltage_nom_v: float = field(default=1.2, metadata={"range": (0.1, 10.0)})
    """Ni-MH nominal cell voltage, V (1.2 V; 168 × 1.2 = 201.6 V)."""
    cell_ocv_slope_v: float = field(default=0.12, metadata={"range": (0.0, 10.0)})
    """Linear OCV rise per unit SoC, V/cell (assumed plateau slope)."""
    cell_ocv_full_rise_v: float = field(default=0.14, metadata={"range": (0.0, 10.0)})
    """Extra OCV near full charge, V/cell (≈ 1.41 V/cell, ≈ 237 V pack, at SoC 1)."""
    cell_ocv_full_width: float = field(default=0.12, metadata={"range": (1e-3, 1.0)})
    """SoC width of the near-full rise, – (assumed)."""
    cell_ocv_empty_drop_v: float = field(default=0.12, metadata={"range": (0.0, 10.0)})
    """OCV drop near empty, V/cell (assumed knee)."""
    cell_ocv_empty_width: float = field(default=0.08, metadata={"range": (1e-3, 1.0)})
    """SoC width of the near-empty knee, – (assumed)."""
    resistance_dis_ohm: float = field(default=0.40, metadata={"range": (1e-4, 100.0)})
    """Pack discharge resistance at mid SoC, Ω (≈ 14 mΩ per 7.2 V module × 28; assumed)."""
    resistance_chg_ohm: float = field(default=0.42, metadata={"range": (1e-4, 100.0)})
    """Pack charge resistance at mid SoC, Ω (assumed, slightly above discharge)."""
    resistance_low_soc_rise: float = field(default=0.8, metadata={"range": (0.0, 100.0)})
    """Relative resistance rise towards SoC 0, – (assumed)."""
    resistance_soc_width: float = field(default=0.1, metadata={"range": (1e-3, 1.0)})
    """SoC width of the resistance rises, – (assumed)."""
    resistance_high_soc_rise_chg: float = field(default=0.8, metadata={"range": (0.0, 100.0)})
    """Relative charge-resistance rise towards SoC 1, – (assumed)."""
    power_dis_max_w: float = field(default=21e3, metadata={"range": (1.0, 1e7)})
    """Discharge power limit, W (Toyota Prius 2004 (THS-II) specification: 21 kW battery output)."""
    power_chg_max_w: float = field(default=21e3, metadata={"range": (1.0, 1e7)})
    """Charge power limit, W (assumed equal to the discharge limit)."""
    current_dis_max_a: float = field(default=150.0, metadata={"range": (0.1, 1e5)})
    """Discharge current limit, A (assumed ≈ 23 C for 6.5 Ah cells)."""
    current_chg_max_a: float = field(default=120.0, metadata={"range": (0.1, 1e5)})
    """Charge current limit, A (assumed)."""
    coulombic_eff_chg: float = field(default=1.0, metadata={"range": (0.5, 1.0)})
    """Charging coulombic efficiency η_c, – (1: losses are all in R; the paper code uses less)."""
    soc_min: float = field(default=0.3, metadata={"range": (0.0, 1.0)})
    """Lower end of the SoC window (enforced), –."""
    soc_max: float = field(default=0.8, metadata={"range": (0.0, 1.0)})
    """Upper end of the SoC window (enforced), –."""
    table_points: int = field(default=101, metadata={"range": (2, 100000)})
    """SoC points of the generated Voc/R tables, –."""
    table_csv: str = ""
    """Optional CSV with columns soc, voc_v, r_dis_ohm, r_chg_ohm; '' = the model above."""

    def __post_init__(self):
        if not 0.0 <= self.soc_min < self.soc_max <= 1.0:
            raise ConfigError(f"BatteryParams.soc_min/soc_max must satisfy 0 ≤ soc_min < soc_max ≤ 1 "
                              f"(got {self.soc_min}, {self.soc_max})")
        for name in ("capacity_ah", "resistance_dis_ohm", "resistance_chg_ohm", "power_dis_max_w",
                     "power_chg_max_w", "current_dis_max_a", "current_chg_max_a"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"BatteryParams.{name} must be > 0 (got {getattr(self, name)!r})")

    @property
    def capacity_c(self) -> float:
        """Capacity in coulombs, C."""
        return self.capacity_ah * _S_PER_H

    @property
    def voltage_nom_v(self) -> float:
        """Nominal pack voltage, V."""
        return self.n_cells * self.cell_voltage_nom_v

    @property
    def energy_nom_j(self) -> float:
        """Nominal pack energy Q·V_nom, J."""
        return self.capacity_c * self.voltage_nom_v


def default_tables(p: BatteryParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(soc, voc_v, r_dis_ohm, r_chg_ohm) of the project's parametric Ni-MH model."""
    s = np.linspace(0.0, 1.0, p.table_points)
    cell = (p.cell_voltage_nom_v + p.cell_ocv_slope_v * (s - 0.5)
            + p.cell_ocv_full_rise_v * np.exp((s - 1.0) / p.cell_ocv_full_width)
            - p.cell_ocv_empty_drop_v * np.exp(-s / p.cell_ocv_empty_width))
    low = 1.0 + p.resistance_low_soc_rise * np.exp(-s / p.resistance_soc_width)
    high = p.resistance_high_soc_rise_chg * np.exp((s - 1.0) / p.resistance_soc_width)
    return s, p.n_cells * cell, p.resistance_dis_ohm * low, p.resistance_chg_ohm * (low + high)


class Battery:
    """Pack model: tables, enforced limits and the SoC update (array namespace ``o`` first)."""

    def __init__(self, params: BatteryParams = BatteryParams()):
        self.params = p = params
        if p.table_csv:
            c = load_table_csv(p.table_csv, ("soc", "voc_v", "r_dis_ohm", "r_chg_ohm"))
            s, voc, rd, rc = c["soc"], c["voc_v"], c["r_dis_ohm"], c["r_chg_ohm"]
            if np.any(rd <= 0) or np.any(rc <= 0) or np.any(voc <= 0):
                raise ConfigError(f"{p.table_csv}: voltages and resistances must be > 0")
        else:
            s, voc, rd, rc = default_tables(p)
        self.voc_map = Map1D.from_points("battery voc", s, voc)
        self.r_dis_map = Map1D.from_points("battery r_dis", s, rd)
        self.r_chg_map = Map1D.from_points("battery r_chg", s, rc)
        self._q = p.capacity_c
        maps = (self.voc_map, self.r_dis_map, self.r_chg_map)
        shared = all((m.x0, m.dx, m.values.size) == (maps[0].x0, maps[0].dx, maps[0].values.size) for m in maps)
        # the three tables share their SoC axis: one cell lookup and one gather serve all three
        self._cells = tuple(np.stack([m.cell_cols[k] for m in maps]) for k in (0, 1)) if shared else None

    def tables(self, o, soc):
        """(Voc V, R_dis Ω, R_chg Ω) at a state of charge."""
        if o.is_scalar or self._cells is None:
            return self.voc_map(o, soc), self.r_dis_map(o, soc), self.r_chg_map(o, soc)
        i, f = o.interp1_cell(self.voc_map, soc)
        out = self._cells[0].take(i, axis=-1) + self._cells[1].take(i, axis=-1) * f
        return out[0], out[1], out[2]

    def power_limits(self, o, soc, dt_s, tables=None):
        """Feasible terminal power range for one step (``tables`` = :meth:`tables`, if known).

        Returns:
            :class:`~hev_sim.model.states.BatteryLimits`: power_min_w ≤ 0, power_max_w ≥ 0 and
            the kinds that say which limit sets each bound: 0 power, 1 current, 2 SoC window,
            3 Voc²/4R (max only).
        """
        p = self.params
        voc, rd, rc = tables if tables is not None else self.tables(o, soc)
        i_soc_dis = o.maximum((soc - p.soc_min) * self._q / dt_s, 0.0)
        i_soc_chg = o.maximum((p.soc_max - soc) * self._q / (p.coulombic_eff_chg * dt_s), 0.0)
        i_peak = voc / (2.0 * rd)
        i_dis = o.minimum(o.minimum(p.current_dis_max_a, i_soc_dis), i_peak)
        p_dis = voc * i_dis - rd * i_dis * i_dis
        kind_max = o.where(i_dis == i_soc_dis, 2, o.where(i_dis == i_peak, 3, 1))
        kind_max = o.where(p_dis > p.power_dis_max_w, 0, kind_max)
        i_chg = o.minimum(p.current_chg_max_a, i_soc_chg)
        p_chg = voc * i_chg + rc * i_chg * i_chg
        kind_min = o.where(p_chg > p.power_chg_max_w, 0, o.where(i_chg == i_soc_chg, 2, 1))
        return BatteryLimits(power_min_w=-o.minimum(p_chg, p.power_chg_max_w),
                             power_max_w=o.minimum(p_dis, p.power_dis_max_w), kind_min=kind_min,
                             kind_max=kind_max)

    def step(self, o, power_batt_w, soc, dt_s, tables=None):
        """Current, voltage, chemical power, loss and next SoC for a (feasible) terminal power.

        Args:
            power_batt_w: terminal power, W (positive = discharging); must respect power_limits.
            soc: state of charge, – (0–1).
            dt_s: step length, s.

        Returns:
            :class:`~hev_sim.model.states.BatteryState`; its power_chem_w is the rate of change of
            stored energy (Voc·I, or Voc·η_c·I when charging), so loss = power_chem − power_batt.
        """
        voc, rd, rc = tables if tables is not None else self.tables(o, soc)
        r = o.where(power_batt_w > 0.0, rd, rc)
        disc = o.maximum(voc * voc - 4.0 * r * power_batt_w, 0.0)
        current = (voc - o.sqrt(disc)) / (2.0 * r)
        i_eff = o.where(current > 0.0, current, self.params.coulombic_eff_chg * current)
        soc_next = soc - i_eff * dt_s / self._q
        chem = voc * i_eff
        return BatteryState(soc_next=soc_next, power_w=power_batt_w, current_a=current,
                            voltage_v=voc - r * current, power_chem_w=chem,
                            power_loss_w=chem - power_batt_w)
