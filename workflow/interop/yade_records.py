"""Running a script of :mod:`.yade_export` and reading what it recorded into NumPy arrays.

Files in the output directory (written by the script):
    * ``meta.json``: Yade's version, per phase its steps, wall time [s], unbalanced force,
      contacts and bonds at its end, ``done`` (false with ``error`` when the script failed);
    * ``series.txt``: one row per recorded step, columns named in its header (``step``,
      ``b<id>_<pos|vel|angvel|force|torque>_<x|y|z>``, ``tool_force_<x|y|z>``, ``contacts``,
      ``bonds``, ``first_<fn|fs|mb|mt>_<x|y|z>``);
    * ``<phase>_spheres.txt`` (engine sphere id, x, y, z, radius), ``<phase>_bodies.txt``
      (engine body id, position, velocity, mass) and ``<phase>_contacts.txt`` (kind and
      engine id of both sides: 0 sphere, 1 wall, 2 tool triangle; Yade's normalForce and
      shearForce vectors; bonded) for the phases that dump.
All in SI units; the ids are the engine's (``SceneBuilder`` order), not Yade's.
"""
import ast
import json
import shutil
import subprocess
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

SPHERE, WALL, TOOL = 0, 1, 2  # contact side kinds in the dumps


class YadeFailed(RuntimeError):
    """The Yade script did not finish (its error and the tail of its output attached)."""


def yade_executable():
    """Path of the ``yade`` command, or None when Yade is not installed."""
    return shutil.which("yade")


@dataclass
class YadeRecords:
    """What a script recorded.

    meta: ``meta.json``; series: column name -> (n,) array, and every ``*_x/_y/_z`` triple
    also as ``name -> (n, 3)``; dumps: phase name -> {"spheres", "bodies", "contacts"} ->
    2-D array (columns as in the module docstring); seconds: wall time of the Yade process.
    """

    meta: dict
    series: dict = field(default_factory=dict)
    dumps: dict = field(default_factory=dict)
    seconds: float = float("nan")

    def phase(self, name):
        """The meta record of phase ``name``."""
        for p in self.meta["phases"]:
            if p["name"] == name:
                return p
        raise KeyError(f"no phase {name!r} in {[p['name'] for p in self.meta['phases']]}")


def _columns(path):
    with open(path) as fh:
        first = fh.readline()
    return first.lstrip("#").split()


def read_table(path):
    """A ``numpy.savetxt`` file with a header line of column names: ``(names, (n, k))``."""
    names = _columns(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # an empty table (no contacts)
        data = np.loadtxt(path, ndmin=2)
    return names, data.reshape(-1, len(names))


def read_series(path):
    """``series.txt`` as a dict of columns plus the (n, 3) vector triples."""
    names, data = read_table(path)
    out = {n: data[:, k] for k, n in enumerate(names)}
    for n in names:
        if n.endswith("_x") and n[:-2] + "_z" in out:
            base = n[:-2]
            out[base] = np.column_stack([out[base + "_x"], out[base + "_y"], out[base + "_z"]])
    return out


def read_records(out_dir, seconds=float("nan")):
    """Everything the script wrote into ``out_dir``; raises :class:`YadeFailed` when the
    script did not finish."""
    out_dir = Path(out_dir)
    meta_path = out_dir / "meta.json"
    if not meta_path.exists():
        raise YadeFailed(f"{out_dir}: no meta.json (the Yade script did not run to its end)")
    meta = json.loads(meta_path.read_text())
    if not meta.get("done"):
        raise YadeFailed(f"{out_dir}: the Yade script failed:\n{meta.get('error', '?')}")
    rec = YadeRecords(meta=meta, seconds=seconds)
    series = out_dir / "series.txt"
    if series.exists():
        rec.series = read_series(series)
    for p in meta["phases"]:
        parts = {}
        for key in ("spheres", "bodies", "contacts"):
            path = out_dir / f"{p['name']}_{key}.txt"
            if path.exists():
                parts[key] = read_table(path)[1]
        if parts:
            rec.dumps[p["name"]] = parts
    return rec


def run_script(text, work_dir, threads=1, timeout=None, yade="yade"):
    """Write ``text`` to ``work_dir/scene.py``, run it headless (``yade -n -x -j<threads>``)
    and read its records (the script's ``OUT`` should be ``work_dir`` or inside it).

    Raises :class:`YadeFailed` with the tail of Yade's output when it fails or times out.
    """
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    script = work_dir / "scene.py"
    script.write_text(text)
    out_dir = _out_dir(text, work_dir)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([yade, "-n", "-x", f"-j{int(threads)}", str(script)],
                              cwd=work_dir, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise YadeFailed(f"yade timed out after {timeout} s: {script}") from e
    seconds = time.perf_counter() - t0
    (work_dir / "yade.log").write_text(proc.stdout + "\n--- stderr ---\n" + proc.stderr)
    try:
        return read_records(out_dir, seconds)
    except YadeFailed as e:
        tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-30:])
        raise YadeFailed(f"{e}\nexit code {proc.returncode}; output tail:\n{tail}") from None


def _out_dir(text, default):
    for line in text.splitlines():
        if line.startswith("OUT = "):
            return Path(ast.literal_eval(line[6:]))  # a repr'd string written by the exporter
    return Path(default)
