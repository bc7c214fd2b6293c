"""The context of an analysis verb: an experiments file, a preset, optional overrides, and
where their results are."""
from pathlib import Path

import xarray as xr

from ..campaign.config import CommandError, ConfigError, load_experiments, parse_overrides
from ..campaign.dataset import campaign_file
from ..campaign.executor import campaign_specs, variant_name
from .conditions import (
    analytic_from_conditions,
    matrix_conditions,
    simulated_from_campaign,
    tool_widths,
)
from .lab_measured import load_lab_measured
from .measured import MeasuredDataError, load_measured


class Context:
    """An experiments file, a preset, optional overrides, and where their results are."""

    def __init__(self, args):
        try:
            self.exp = load_experiments(args.config)
            self.preset = args.preset or self.exp.default_preset
            self.overrides = parse_overrides(getattr(args, "set", None),
                                             getattr(args, "replicates", None))
            self.specs = campaign_specs(self.exp, self.preset, args.config, self.overrides)
        except ConfigError as e:
            raise CommandError(str(e)) from None
        self.config = Path(args.config)
        self.results = Path(args.results)
        self.variant = variant_name(self.overrides)
        self.widths = tool_widths(self.exp, self.config.parent)
        self.conditions = matrix_conditions(self.specs, self.widths)

    @property
    def folder(self) -> Path:
        """``results/<campaign>/<preset>``."""
        return campaign_file(self.results, self.specs).parent

    def campaign(self) -> xr.Dataset:
        path = campaign_file(self.results, self.specs, self.variant)
        if not path.is_file():
            variant = " " + " ".join(f"--set {k}={v}" for k, v in self.overrides.items())
            raise CommandError(f"{path}: no campaign dataset; run `soilbin run --preset "
                               f"{self.preset}{variant.rstrip()}` first")
        with xr.open_dataset(path, engine="netcdf4") as ds:
            return ds.load()

    def simulated(self):
        return simulated_from_campaign(self.campaign(), self.conditions)

    def analytic(self):
        return analytic_from_conditions(self.conditions, self.exp)

    def measured_path(self, given):
        if given:
            return Path(given)
        if self.exp.measured is None:
            raise CommandError(f"{self.config}: measured: not set; pass --measured FILE")
        return self.config.parent / self.exp.measured.file.format(preset=self.preset)

    def moisture_models(self) -> dict:
        """Moisture [%] -> soil model: the measured conditions, else the models' moistures."""
        if self.exp.measured is not None:
            return dict(self.exp.measured.conditions)
        return {m.moisture_pct: name for name, m in self.exp.models.items()
                if m.moisture_pct is not None}

    def measured(self, given=None):
        if self.exp.measured is None and given is None:
            raise CommandError(f"{self.config}: measured: not set; pass --measured FILE")
        try:
            return load_measured(self.measured_path(given), self.widths, self.moisture_models())
        except MeasuredDataError as e:
            raise CommandError(str(e)) from None

    def lab_path(self, given=None):
        """``given``, else ``measured.lab_file`` (``{preset}`` replaced, relative to the
        experiments file), else None."""
        if given is not None:
            return Path(given)
        m = self.exp.measured
        if m is None or not m.lab_file:
            return None
        return self.config.parent / m.lab_file.format(preset=self.preset)

    def measured_lab(self, given=None):
        """The measured lab strengths (:mod:`.lab_measured`) of :meth:`lab_path`, validated;
        None when no file is named."""
        path = self.lab_path(given)
        if path is None:
            return None
        try:
            return load_lab_measured(path, self.moisture_models())
        except MeasuredDataError as e:
            raise CommandError(str(e)) from None
