"""The plot a drum sweep ends with: the dynamic angle of repose against the Froude number."""
from __future__ import annotations

import math

from ..io.atomic import atomic_path

#: Flow regimes of a rotating drum by Froude number Fr = omega^2 R / g (Mellmann, Powder
#: Technol. 118, 251, 2001; the bounds are approximate and overlap in practice).
REGIMES = ((1e-4, "slumping"), (1e-2, "rolling"), (1e-1, "cascading"), (1.0, "cataracting"),
           (math.inf, "centrifuging"))
#: Keys that set the speed: the x axis, not a curve of their own.
SPEED_KEYS = ("rpm",)


def angle_against_froude(rows, varied, path) -> str:
    """Angle of repose (+- its standard error) against Froude number, one curve per
    combination of the other varied keys (friction, fill...), regimes shaded; to ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = [r for r in rows if r["status"] == "done" and r["froude"] > 0]
    others = [k for k in varied if k not in SPEED_KEYS]
    curves: dict = {}
    for r in done:
        curves.setdefault(tuple(r.get(k) for k in others), []).append(r)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    for label, group in sorted(curves.items(), key=lambda kv: str(kv[0])):
        group.sort(key=lambda r: r["froude"])
        ax.errorbar([r["froude"] for r in group], [r["angle_deg"] for r in group],
                    yerr=[r["angle_se_deg"] for r in group], marker="o", ms=4, capsize=3,
                    label=", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                                    for k, v in zip(others, label)) or None)
    ax.set_xscale("log")
    lo, hi = ax.get_xlim()
    lower = 0.0
    for k, (upper, name) in enumerate(REGIMES):
        a, b = max(lower, lo), min(upper, hi)
        if a < b:
            ax.axvspan(a, b, color="0.5", alpha=0.08 * (k % 2 + 1), lw=0)
            ax.text(math.sqrt(a * b), 0.98, name, transform=ax.get_xaxis_transform(), ha="center", va="top",
                    fontsize=8, color="0.3")
        lower = upper
    ax.set_xlim(lo, hi)
    ax.set_xlabel("Froude number  $\\omega^2 R / g$")
    ax.set_ylabel("dynamic angle of repose [deg]")
    ax.set_title("error bars: one standard error of the steady mean")
    if others:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return path
