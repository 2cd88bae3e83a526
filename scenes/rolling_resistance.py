"""The same drum with rolling resistance off and on: what the rolling model does to the flow.

    python scenes/rolling_resistance.py           # -> renders/rolling_resistance/{none,sds}/

Runs scenes/rotating_drum.py twice from the same seeded fill, with
``rolling=None`` and with ``rolling="sds"`` (Table 1: mu_r = 0.05), and prints
the dynamic angle of repose of each, averaged over the second half of the
run. Extra options are passed to rotating_drum.py (e.g. --duration 3).
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import rotating_drum  # noqa: E402


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    out = os.path.join("renders", "rolling_resistance")
    if "--out" in argv:
        k = argv.index("--out")
        out = argv[k + 1]
        del argv[k:k + 2]
    results = {}
    for model in ("none", "sds"):
        r = rotating_drum.run(argv + ["--rolling", model, "--out", os.path.join(out, model), "--quiet"])
        half = r["rows"][len(r["rows"]) // 2:]
        results[model] = (float(np.nanmean([row["angle_of_repose_deg"] for row in half])), r)
        print(f"rolling {model:>4}: dynamic angle of repose {results[model][0]:.1f} deg "
              f"({len(r['rows'])} frames in {os.path.join(out, model)})")
    print(f"rolling resistance raises the angle by {results['sds'][0] - results['none'][0]:+.1f} deg")
    return results


if __name__ == "__main__":
    main()
