"""Candidate effects: the shapes a model error can take over the factors of a campaign.

An effect is a regressor ``x`` over the measured conditions (speed v [m/s], tool width w [m],
soil condition: wet = the cohesive model / the higher moisture). Each shape is centred on the
conditions it is evaluated on and scaled to unit range, so an effect of magnitude ``a`` changes
``ln(draught)`` by ``a`` from the lowest to the highest level of its factor; ``scale`` is the
constant 1 (a uniform bias of ``a`` in ``ln``).

:func:`apply_effect` puts an effect into data (``M = S exp(a x)``, used by ``soilbin synth``);
the diagnosis (:mod:`.diagnose`) fits the same regressors to the residuals ``ln(S / M)``.
"""
import numpy as np
import pandas as pd

EFFECTS = ("none", "scale", "speed_linear", "speed_quadratic", "width", "moisture",
           "width_x_moisture")
FACTORS = dict(scale=(), speed_linear=("speed",), speed_quadratic=("speed",), width=("width",),
               moisture=("moisture",), width_x_moisture=("width", "moisture"))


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


def regressor(effect: str, conditions: pd.DataFrame) -> np.ndarray:
    """The regressor ``x`` (n,) of ``effect`` on ``conditions`` (see the module docstring)."""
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
    if effect == "none":
        return np.zeros(n)
    raise ValueError(f"unknown effect {effect!r}; allowed: {list(EFFECTS)}")


def apply_effect(draught, conditions: pd.DataFrame, effect: str, magnitude: float):
    """``draught * exp(magnitude * x)`` for the effect's regressor ``x`` on ``conditions``."""
    return np.asarray(draught, float) * np.exp(magnitude * regressor(effect, conditions))
