"""The cause catalogue: the mechanisms that can make the simulation wrong, each with the
parameter (a key path of a run) that sets it, and each candidate effect of the diagnosis with
its physical causes and the mechanisms that can produce it (the catalogue itself is the data
file ``causes.toml``).

The causes are the failure modes the DEM tillage literature reports (see
``../shared/reference/tillage-literature.md`` sec. 3): a rate-independent contact law cannot
make draught grow with speed except through inertia; a bed that is too loose under-predicts
the inertial (v^2) part; particles large against the tool blur the tool-size effect; bonds
that are too weak or too strong, or whose strength does not scale with particle size, bias the
cohesive model, and more for one tool size than another; the tool-soil interface (soil-metal
friction, adhesion of wet soil) acts on the tool's face.
"""
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from ..campaign.config import MODEL_SCOPE

DIRECTIONS = ("both", "up", "down")


class SearchAxis:
    """The search axis of a parameter with a ``log`` flag: log10 of the value on a log scale,
    the value itself otherwise."""

    def to_unit(self, value: float) -> float:
        """Position on the search axis."""
        return math.log10(value) if self.log else float(value)

    def from_unit(self, u: float) -> float:
        """The value at search-axis position ``u``."""
        return 10.0**u if self.log else float(u)


@dataclass(frozen=True)
class Mechanism(SearchAxis):
    """A mechanism: the key path ``parameter`` of a run that sets it (and the paths ``tied``
    to it, set to the same value; ``fixed`` {path: value} set first while it acts), its
    search bounds and scale (``log``: log10), its neutral value ``off`` when the parameter is
    unset, the ``step`` (on the search axis) and ``direction`` of its signature, and the
    lab test of the soil alone that sees it."""

    name: str
    parameter: str
    lower: float
    upper: float
    description: str
    step: float
    log: bool = False
    direction: str = "both"
    tied: tuple = ()
    fixed: dict = field(default_factory=dict)
    off: Optional[float] = None
    cohesive_only: bool = False  # acts on the cohesive soil model only
    lab: str = ""  # the virtual lab test that sees it (``soilbin labtest <lab>``), if any

    def __post_init__(self):
        if not self.lower < self.upper or (self.log and self.lower <= 0):
            raise ValueError(f"mechanism {self.name}: need 0 < lower < upper on a log scale, "
                             f"lower < upper otherwise; got {self.lower}, {self.upper}")
        if self.direction not in DIRECTIONS or self.step <= 0:
            raise ValueError(f"mechanism {self.name}: direction must be one of "
                             f"{list(DIRECTIONS)} and step > 0; got {self.direction!r}, "
                             f"{self.step}")

    @property
    def keys(self) -> tuple:
        """The key paths the mechanism sets: its parameter and those tied to it."""
        return (self.parameter,) + tuple(self.tied)

    def acts_on(self, law: str) -> bool:
        """Whether the mechanism acts on a soil model of contact law ``law``."""
        return not self.cohesive_only or law == "cohfrict"

    def overrides(self, value: float, models: dict) -> dict:
        """The run overrides that set the mechanism to ``value`` in a campaign of ``models``
        ({name: contact law}): its fixed keys, then its parameter and the keys tied to it;
        scoped to the models it acts on (``models.<name>.<path>``) unless it acts on all."""
        changes = {**self.fixed, **dict.fromkeys(self.keys, float(value))}
        if not self.cohesive_only:
            return changes
        return {f"{MODEL_SCOPE}{m}.{k}": v for m, law in models.items() if self.acts_on(law)
                for k, v in changes.items()}

    def levels(self, current: float) -> tuple:
        """The two values beside ``current`` at which the signature is taken: one step to
        each side, or one and two steps in ``direction`` (each kept inside the bounds)."""
        u, lo, hi = self.to_unit(current), self.to_unit(self.lower), self.to_unit(self.upper)
        sign = dict(up=1.0, down=-1.0).get(self.direction)
        offsets = (-self.step, self.step) if sign is None else (sign * self.step,
                                                                 2 * sign * self.step)
        return tuple(self.from_unit(min(hi, max(lo, u + d))) for d in offsets)


CATALOGUE = Path(__file__).with_name("causes.toml")


def read_catalogue(path=CATALOGUE):
    """``(mechanisms, causes)`` of a catalogue file: ``{name: Mechanism}`` and ``{effect:
    {"cause": text, "mechanisms": [names]}}``; a cause naming an unknown mechanism is an
    error that names the file."""
    data = tomllib.loads(Path(path).read_text())
    mechanisms = {}
    for name, row in data["mechanisms"].items():
        try:
            mechanisms[name] = Mechanism(name=name, **{**row, "tied": tuple(row.get("tied", ()))})
        except (TypeError, ValueError) as e:
            raise ValueError(f"{path}: mechanisms.{name}: {e}") from None
    causes = {effect: dict(cause=row["cause"], mechanisms=list(row["mechanisms"]))
              for effect, row in data["causes"].items()}
    for effect, row in causes.items():
        unknown = sorted(set(row["mechanisms"]) - set(mechanisms))
        if unknown:
            raise ValueError(f"{path}: causes.{effect} names unknown mechanisms {unknown}; "
                             f"known: {sorted(mechanisms)}")
    return mechanisms, causes


MECHANISMS, CAUSES = read_catalogue()
TOOL_LEVEL_CAUSE = "tool_level"  # the catalogue's entry of every "tool=<name>" effect


def cause_of(effect: str, catalogue=None) -> dict:
    """``{"cause": text, "mechanisms": [names]}`` of ``effect`` in ``catalogue`` (default the
    project's :data:`CAUSES`); an effect ``tool=<name>`` takes the ``tool_level`` entry with
    the tool's name in its text."""
    catalogue = CAUSES if catalogue is None else catalogue
    tool = effect.partition("=")[2] if "=" in effect else None
    row = catalogue[TOOL_LEVEL_CAUSE if tool is not None else effect]
    return dict(cause=row["cause"].format(tool=tool) if tool else row["cause"],
                mechanisms=list(row["mechanisms"]))
