"""Model selection over (trend, number of harmonics, discount factor) by NME diagnostics.

The paper: "the final choice of the parameters for each model was guided by diagnostics
of the NME ... We chose the models that yield the best diagnostics during the stick
regimes." :func:`select_model` runs the DLM for every point of the grid (cheap: the
filter runs at millions of samples per second) and ranks them by

1. the pooled Ljung-Box ratio ``Q / df`` over stick windows (lower: less autocorrelation),
2. the Shapiro-Wilk ``W`` of the pooled stick NME (higher: closer to normal),

combined as the sum of the two ranks (ties broken by the Ljung-Box ratio). Rank 1 is the
best model.
"""
from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from grandata.regime.tables import as_series

from .diagnostics import diagnostics
from .dlm import as_spec, model_input, resolve_input, run
from .spec import ModelSpec, ResolvedSpec

__all__ = ["select_model"]


def select_model(y: Any, spec: ModelSpec | str | Mapping[str, Any], stick: Any = None, *,
                 harmonics: Iterable[int] = (1, 2, 3), deltas: Iterable[float] = (0.5, 0.6, 0.67, 0.8, 0.9, 0.93, 0.97),
                 trends: Iterable[str] | None = None, lags: int = 20, burn_in: int = 0, skip: int = 0):
    """Rank ``(trend, harmonics, delta)`` variants of a model by NME diagnostics on stick windows.

    Parameters
    ----------
    y : array_like or DataArray
        The measure.
    spec : ModelSpec, preset name or mapping
        The base model (trend, omega, prior ... are kept; omega is resolved once).
    stick : boolean array_like, optional
        Stick mask (default: the whole series).
    harmonics, deltas : iterables
        The grid.
    trends : iterable of {"level", "linear", "exponential"}, optional
        Trends to try (default: the base spec's only). The NME scale differs between
        trends; the ranking uses scale-free diagnostics (Ljung-Box ratio, Shapiro-Wilk
        W), so trends compete fairly.
    lags, burn_in, skip : int
        Passed to :func:`grandata.models.diagnostics`.

    Returns
    -------
    pandas.DataFrame
        One row per model, sorted best first, columns ``harmonics``, ``delta``, ``trend``,
        ``lb_ratio``, ``lb_pvalue``, ``sw_stat``, ``sw_pvalue``, ``nme_std``,
        ``n_reinit``, ``turn_in_memory`` (``omega / (1 - delta)``, the angle the
        fundamental turns within the filter's memory: below ~0.6 rad the exponential
        level cannot be told apart from the harmonics), ``score`` (sum of ranks) and
        ``rank``.
    """
    import pandas as pd

    s = as_spec(spec)
    base = s.spec if isinstance(s, ResolvedSpec) else s
    arr = as_series(y, "y", allow_nan=True, allow_empty=True)[0]
    x = model_input(arr, base)[0]
    if isinstance(base.omega, str):
        # resolve omega once, with the base spec's harmonics (>= 1 so that it is estimated)
        omega = resolve_input(x, base.replace(harmonics=max(base.harmonics, 1))).omega
        base = base.replace(omega=omega)
    rows = []
    trend_list = tuple(trends) if trends is not None else (base.trend,)
    for tr in trend_list:
        if tr not in ("level", "linear", "exponential"):
            raise ValueError(f"select_model: unknown trend {tr!r}")
    # the log transform with an exponential trend is not a model (log-linear is linear + log)
    grid = [(tr, int(h), float(d)) for tr in trend_list for h in harmonics for d in deltas
            if not (tr == "exponential" and base.transform == "log")]
    for tr, h, d in grid:
        sp = base.replace(trend=tr, harmonics=h, delta=d)
        with warnings.catch_warnings():
            # a grid visits unidentifiable corners on purpose (see run's warning)
            warnings.simplefilter("ignore", UserWarning)
            ds = run(arr, sp)
        r = diagnostics(ds.nme.values, stick, lags=lags, burn_in=burn_in, skip=skip)
        rows.append({"harmonics": h, "delta": d, "trend": tr, "lb_ratio": r["lb_ratio"],
                     "lb_pvalue": r["lb_pvalue"], "sw_stat": r["sw_stat"], "sw_pvalue": r["sw_pvalue"],
                     "nme_std": r["nme_std"], "n_reinit": int(ds.attrs["n_reinit"]),
                     "turn_in_memory": float(sp.omega) / (1.0 - d) if d < 1 and h else float("inf")})
    if not rows:
        raise ValueError("select_model: empty grid (harmonics and deltas must not be empty)")
    df = pd.DataFrame(rows)
    lb_rank = df["lb_ratio"].rank(method="min", na_option="bottom")
    sw_rank = (-df["sw_stat"]).rank(method="min", na_option="bottom")
    df["score"] = lb_rank + sw_rank
    df = df.sort_values(["score", "lb_ratio"], na_position="last", kind="stable").reset_index(drop=True)
    df["rank"] = np.arange(1, len(df) + 1)
    df.attrs["omega"] = float(base.omega)
    df.attrs["trend"] = base.trend
    return df
