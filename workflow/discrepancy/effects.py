"""Candidate effects: the shapes a model error can take over the factors of a campaign.

An effect is a regressor ``x`` over the measured conditions (speed v [m/s], tool width w [m],
soil condition: wet = the cohesive model / the higher moisture; the simulated draught S [N]).
Each shape is centred on the conditions it is evaluated on and scaled to unit range, so an
effect of magnitude ``a`` changes ``ln(draught)`` by ``a`` from the lowest to the highest level
of its factor; ``scale`` is the constant 1 (a uniform bias of ``a`` in ``ln``).

* ``speed_x_moisture``: the speed trend differs between the soils (centred speed times centred
  soil indicator).
* ``offset``: an additive force F [N], the same at every condition (M = S - F): in ln space
  ``ln(S/M) = -ln(1 - F/S)``, whose first-order term is ``F/S``, so the regressor is 1/S over
  its range, not centred (an offset has no mean of its own to remove). A linear term in the
  one space every other effect lives in keeps the fits nested and the selection's statistics
  comparable; :mod:`.diagnose` then fits F exactly. The bend of ``-ln(1 - F/S)`` against
  ``F/S`` is under 10 % of the effect for F < S/5 (28 % at S/2). Not ``2 / (S + M)``, whose
  error is of third order: M's scatter in the regressor correlates it with the noise of
  ``ln(S/M)``, and beside a width trend that made the offset significant in pure noise.
* ``tool=<name>``: the conditions of one tool alone are off by a common factor (a tool level
  of :func:`shapes`, one per tool of the conditions).

:func:`apply_effect` puts an effect into data (``M = S exp(a x)``; for ``offset``, ``M = S +
a`` with ``a`` in N; used by ``soilbin synth``); the diagnosis (:mod:`.diagnose`) fits the
same regressors to the residuals ``ln(S / M)``.
"""
import numpy as np
import pandas as pd

EFFECTS = ("none", "scale", "speed_linear", "speed_quadratic", "width", "moisture",
           "width_x_moisture", "speed_x_moisture", "offset")
TOOL_LEVEL = "tool="  # prefix of the effects confined to one tool: "tool=medium"
FACTORS = dict(scale=(), speed_linear=("speed",), speed_quadratic=("speed",), width=("width",),
               moisture=("moisture",), width_x_moisture=("width", "moisture"),
               speed_x_moisture=("speed", "moisture"), offset=("draught",))


def _unit_range(values):
    """``values`` centred on their mean and divided by their range (zeros if constant)."""
    values = np.asarray(values, float)
    span = values.max() - values.min()
    return (values - values.mean()) / span if span > 0 else np.zeros_like(values)


def condition_factors(conditions: pd.DataFrame) -> dict:
    """The factors of ``conditions`` (columns ``speed_m_s``, ``width_m``, ``moisture_pct``):
    speed, width, and ``wet`` (1 for the higher of the moisture levels, else 0)."""
    moisture = np.asarray(conditions["moisture_pct"], float)
    wet = (moisture > 0.5 * (moisture.min() + moisture.max())).astype(float)
    return dict(speed=np.asarray(conditions["speed_m_s"], float),
                width=np.asarray(conditions["width_m"], float), wet=wet)


def shapes(conditions: pd.DataFrame) -> tuple:
    """The shapes (effects but ``none`` and ``scale``) that may be fitted on ``conditions``:
    the fixed ones, then one ``tool=<name>`` per tool (in order of width)."""
    tools = conditions.drop_duplicates("tool").sort_values("width_m", kind="stable").tool
    return EFFECTS[2:] + tuple(f"{TOOL_LEVEL}{t}" for t in tools)


def regressor(effect: str, conditions: pd.DataFrame) -> np.ndarray:
    """The regressor ``x`` (n,) of ``effect`` on ``conditions`` (see the module docstring;
    ``offset`` needs the column ``simulated_N``, a ``tool=<name>`` the column ``tool``)."""
    if effect.startswith(TOOL_LEVEL):
        return _unit_range(np.asarray(conditions["tool"]) == effect[len(TOOL_LEVEL):])
    f = condition_factors(conditions)
    n = len(f["speed"])
    if effect == "scale":
        return np.ones(n)
    if effect == "speed_linear":
        return _unit_range(f["speed"])
    if effect == "speed_quadratic":
        return _unit_range(f["speed"] ** 2)
    if effect == "width":
        return _unit_range(f["width"])
    if effect == "moisture":
        return _unit_range(f["wet"])
    if effect == "width_x_moisture":
        return _unit_range(_unit_range(f["width"]) * _unit_range(f["wet"]))
    if effect == "speed_x_moisture":
        return _unit_range(_unit_range(f["speed"]) * _unit_range(f["wet"]))
    if effect == "offset":
        if "simulated_N" not in conditions:
            raise ValueError("the offset effect needs the simulated draught (column "
                             "'simulated_N')")
        inverse = 1.0 / np.asarray(conditions["simulated_N"], float)
        span = inverse.max() - inverse.min()
        return inverse / span if span > 0 else np.zeros_like(inverse)
    if effect == "none":
        return np.zeros(n)
    raise ValueError(f"unknown effect {effect!r}; allowed: {list(EFFECTS)} or "
                     f"'{TOOL_LEVEL}<tool name>'")


def apply_effect(draught, conditions: pd.DataFrame, effect: str, magnitude: float):
    """``draught * exp(magnitude * x)`` for the effect's regressor ``x`` on ``conditions``;
    for ``offset``, ``draught + magnitude`` (a force in N)."""
    draught = np.asarray(draught, float)
    if effect == "offset":
        return draught + magnitude
    return draught * np.exp(magnitude * regressor(effect, conditions))
