"""The cause catalogue: each candidate effect, its physical causes, and the model extensions
that can remove it, each with the one parameter (a key path of a run) that calibrates it
(the catalogue itself is the data file ``causes.toml``).

The causes are the failure modes the DEM tillage literature reports (see
``../shared/reference/tillage-literature.md`` sec. 3): a rate-independent contact law cannot
make draught grow with speed except through inertia; a bed that is too loose under-predicts
the inertial (v^2) part; particles large against the tool blur the tool-size effect; bonds
that are too weak or too strong, or whose strength does not scale with particle size, bias the
cohesive model, and more for one tool size than another.
"""
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Optional


@dataclass(frozen=True)
class Extension:
    """A model extension: its calibration parameter (key path of a run), bounds and scale."""

    name: str
    parameter: str
    lower: float
    upper: float
    log: bool  # search the parameter on a log scale
    description: str
    cohesive_only: bool = False  # acts on the cohesive soil model only
    off: Optional[float] = None  # the value that means "off" when the parameter is None

    def acts_on(self, law: str) -> bool:
        """Whether the extension acts on a soil model of contact law ``law``."""
        return not self.cohesive_only or law == "cohfrict"


CATALOGUE = Path(__file__).with_name("causes.toml")


def read_catalogue(path=CATALOGUE):
    """``(extensions, causes)`` of a catalogue file: ``{name: Extension}`` and ``{effect:
    {"cause": text, "extensions": [names]}}``; a cause naming an unknown extension is an
    error that names the file."""
    data = tomllib.loads(Path(path).read_text())
    extensions = {name: Extension(name=name, **row) for name, row in data["extensions"].items()}
    causes = {effect: dict(cause=row["cause"], extensions=list(row["extensions"]))
              for effect, row in data["causes"].items()}
    for effect, row in causes.items():
        unknown = sorted(set(row["extensions"]) - set(extensions))
        if unknown:
            raise ValueError(f"{path}: causes.{effect} names unknown extensions {unknown}; "
                             f"known: {sorted(extensions)}")
    return extensions, causes


EXTENSIONS, CAUSES = read_catalogue()
TOOL_LEVEL_CAUSE = "tool_level"  # the catalogue's entry of every "tool=<name>" effect


def cause_of(effect: str, catalogue=None) -> dict:
    """``{"cause": text, "extensions": [names]}`` of ``effect`` in ``catalogue`` (default the
    project's :data:`CAUSES`); an effect ``tool=<name>`` takes the ``tool_level`` entry with
    the tool's name in its text."""
    catalogue = CAUSES if catalogue is None else catalogue
    tool = effect.partition("=")[2] if "=" in effect else None
    row = catalogue[TOOL_LEVEL_CAUSE if tool is not None else effect]
    return dict(cause=row["cause"].format(tool=tool) if tool else row["cause"],
                extensions=list(row["extensions"]))
