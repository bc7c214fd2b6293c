"""Where the benchmarks keep what they measured: JSON lines in ``benchmarks/results/``."""
import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def record(name, line):
    """Print ``line`` (a JSON-able dict) and append it to ``results/<name>.jsonl``."""
    print(json.dumps(line), flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    with (RESULTS / f"{name}.jsonl").open("a") as f:
        f.write(json.dumps(line) + "\n")
