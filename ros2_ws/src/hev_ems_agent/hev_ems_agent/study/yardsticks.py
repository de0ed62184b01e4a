"""The training-free yardsticks beside every DDPG fuel figure: the rule-based strategy and ECMS.

Both come from :mod:`hev_sim.control.baselines` with their default configs (one setting for every
cycle, holding the SoC they start at), are evaluated by :func:`hev_sim.control.evaluate.evaluate` from
the study's ``soc_init`` on the target cycle and on every ``extra_cycles`` entry, and become
fuel entries (``evaluation.fuel_entry``: % of DP, final SoC) that the fuel tables put next to
each DDPG row of the same cycle. They need no training, so they say what a DDPG policy must at
least reach; their results are cached on disk beside the DP cache (they are deterministic and
ECMS takes tens of seconds per cycle).
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from hev_sim.configtools import atomic_write_text

#: Cache format; bump when an entry's fields or the evaluation change.
CACHE_VERSION = 2

#: Entry keys of caches written before the L/100 km rename → their names now (same values).
LEGACY_KEYS = {"fuel_l_100km_corrected": "fuel_l_per_100km_corrected",
               "fuel_l_100km": "fuel_l_per_100km"}


def yardstick_policies(vehicle, dt_s: float) -> dict:
    """{"rule", "ECMS"} → the training-free policy every DDPG figure is shown beside."""
    from hev_sim.control.baselines.ecms import EcmsPolicy
    from hev_sim.control.baselines.rule import RuleBasedPolicy
    return {"rule": RuleBasedPolicy(vehicle, None, dt_s), "ECMS": EcmsPolicy(vehicle, None, dt_s)}


def cache_key(cycle, soc0: float, vehicle) -> str:
    """Hex digest of what a yardstick result depends on (trace, SoC₀, vehicle, configs)."""
    from hev_sim.control.baselines.dp.cache import cache_key as dp_cache_key
    from hev_sim.control.baselines.dp.solver import DPConfig
    from hev_sim.control.baselines.ecms import EcmsConfig
    from hev_sim.control.baselines.rule import RuleConfig
    h = hashlib.sha256(f"yardsticks-v{CACHE_VERSION}".encode())
    h.update(dp_cache_key(cycle, vehicle, float(soc0), DPConfig()).encode())  # trace, vehicle
    h.update(repr((RuleConfig(), EcmsConfig())).encode())
    return h.hexdigest()[:20]


def yardstick_entries(cycle, soc0: float, dp_res, dp_feasible: bool, cache_dir: Path,
                      vehicle=None) -> dict[str, dict]:
    """{"rule", "ECMS"} → fuel entry on ``cycle`` from ``soc0`` (% of ``dp_res``, final SoC).

    Args:
        cycle: the drive cycle.
        soc0: initial SoC (the study's soc_init).
        dp_res: the DP replay's EvalResult on the cycle (the 100 % reference).
        dp_feasible: whether DP met its terminal SoC constraint.
        cache_dir: folder of the on-disk cache (created on demand).
        vehicle: the Powertrain (default ``Powertrain()``).
    """
    from hev_sim.control.evaluate import evaluate
    from hev_sim.model.powertrain import Powertrain
    from .evaluation import fuel_entry
    vehicle = vehicle if vehicle is not None else Powertrain()
    path = Path(cache_dir) / f"yardsticks_{cache_key(cycle, soc0, vehicle)}.json"
    try:
        raw = json.loads(path.read_text())
        raw = {name: {LEGACY_KEYS.get(k, k): v for k, v in r.items()} for name, r in raw.items()}
    except (OSError, ValueError):
        raw = None
    if raw is None:
        raw = {}
        for name, policy in yardstick_policies(vehicle, cycle.dt_s).items():
            res = evaluate(policy, cycle, vehicle, soc0=float(soc0), name=name)
            raw[name] = {"fuel_l_per_100km_corrected": float(res.fuel_l_per_100km_corrected),
                         "fuel_l_per_100km": float(res.fuel_l_per_100km),
                         "soc_final": float(res.soc_final), "reward_mean": float(res.reward_mean),
                         "infeasible_share": float(res.infeasible_share)}
        atomic_write_text(path, json.dumps(raw, indent=1))
    return {name: fuel_entry(_Result(cycle.name, r), dp_res, dp_feasible, policy=name)
            for name, r in raw.items()}


class _Result:
    """The EvalResult fields ``fuel_entry`` reads, from a cached dict."""

    def __init__(self, cycle: str, r: dict) -> None:
        self.cycle = cycle
        self.fuel_l_per_100km_corrected = r["fuel_l_per_100km_corrected"]
        self.fuel_l_per_100km = r["fuel_l_per_100km"]
        self.soc_final = r["soc_final"]
        self.reward_mean = r["reward_mean"]
        self.infeasible_share = r.get("infeasible_share", float("nan"))
