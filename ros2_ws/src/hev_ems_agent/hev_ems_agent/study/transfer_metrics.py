"""JP / AP / TT of one target learning curve, via ``hev_ems_agent.metrics``.

The definitions live in :mod:`hev_ems_agent.metrics` (JP = mean of the first n_jump episodes,
AP = mean of the last n_conv, TT = first episode from which the trailing moving average stays
within band_rel·|AP| of AP); the study only supplies the windows from its config
(``jp_episodes``, ``ap_episodes``, ``tt_window``, ``tt_band``). TT is NaN when the curve never
settles within the band (shown as 'n/r' in the tables).
"""
from __future__ import annotations

import math
from typing import Sequence

from .config import StudyConfig


def metrics_config(cfg: StudyConfig):
    """The :class:`hev_ems_agent.metrics.TransferMetricsConfig` of the study's windows."""
    from hev_ems_agent.metrics import TransferMetricsConfig
    return TransferMetricsConfig(n_jump=cfg.jp_episodes, n_conv=cfg.ap_episodes,
                                 ma_window=cfg.tt_window, band_rel=cfg.tt_band)


def transfer_metrics(curve: Sequence[float], cfg: StudyConfig,
                     baseline: Sequence[float] | None = None) -> dict[str, float]:
    """{"JP", "AP", "TT"} (+ "AUC" ratio vs ``baseline`` when given) of a mean-reward curve."""
    from hev_ems_agent.metrics import transfer_summary
    res = transfer_summary(list(curve), metrics_config(cfg), baseline=baseline)
    out = {"JP": float(res["jp"]), "AP": float(res["ap"]),
           "TT": float(res["tt"]) if res["tt"] is not None else math.nan}
    if baseline is not None:
        out["AUC"] = float(res["auc_ratio"])
    return out
