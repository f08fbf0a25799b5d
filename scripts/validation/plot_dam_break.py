"""Dam-break surge front Z(T) against Koshizuka & Oka (1996) and the Ritter solution.

usage: scripts/.venv/bin/python scripts/validation/plot_dam_break.py OUT_DIR [OUT_DIR ...] --png FILE

Z = (fluid_max_x + d_p/2) / L and T = t sqrt(2g/L), L = 0.146 m. Also prints the relative
error (Z_sim - Z_data) / Z_data at each tabulated T <= 3 (nearest stats row).
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics, plots  # noqa: E402

DATA_T, DATA_Z = np.array(metrics.DAM_T), np.array(metrics.DAM_Z)


def load(out_dir):
    """Label, T and Z of one run directory."""
    case = io.case(out_dir)
    t, z = metrics.dam_front(out_dir)
    return f"{case['name']}, d_p = {io.spacing(case):g}", np.array(t), np.array(z)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dirs", nargs="+", type=Path)
    ap.add_argument("--png", required=True, type=Path)
    args = ap.parse_args()

    runs = [load(d) for d in args.out_dirs]
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for label, t, z in runs:
        keep = t <= 3.5
        ax.plot(t[keep], z[keep], label=label)
    ax.plot(DATA_T, DATA_Z, "ko", mfc="none", label="Koshizuka & Oka (1996)")
    tr = np.linspace(0, 3.5, 2)
    ax.plot(tr, 1 + 2 * tr, "k--", lw=0.8, label="Ritter, Z = 1 + 2T")
    ax.set(xlabel=r"$T = t\sqrt{2g/L}$", ylabel=r"$Z = x_{front}/L$", xlim=(0, 3.5), ylim=(1, 4.1))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    plots.save(fig, args.png, dpi=150)

    table = DATA_T <= 3
    print("relative error (Z_sim - Z_data) / Z_data at the nearest stats row")
    print(f"{'T':>6} {'Z_data':>7} " + " ".join(f"{label:>28}" for label, _, _ in runs))
    for td, zd in zip(DATA_T[table], DATA_Z[table]):
        cells = []
        for _, t, z in runs:
            i = np.abs(t - td).argmin()
            near = abs(t[i] - td) <= 0.05  # blank where the run does not reach td
            cells.append(f"{(z[i] - zd) / zd:+28.3%}" if near else f"{'-':>28}")
        print(f"{td:6.3f} {zd:7.3f} " + " ".join(cells))


if __name__ == "__main__":
    main()
