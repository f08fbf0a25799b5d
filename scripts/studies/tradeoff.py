"""Error against cost for the runs of scripts/studies/tradeoff (docs/tradeoff.md).

Hysing et al. (2009) test case 1: V_max (maximum of the bubble's mean rise velocity) and
y_c(3) against the TP2D reference; the error of a run is the larger of the two.
Seed water/oil case at t = 0.15 s, against the d_p = 2 mm run: the bubble centroid's rise
since t = 0 and the water/oil interface area ratio A/A0 (and the water column's lift above
its initial level, reported); the error of a run is the larger of the first two.
Wall time: summary.toml of the run. The Pareto front: the runs that no other run beats in
both wall time and error.

usage: scripts/.venv/bin/python scripts/studies/tradeoff.py OUT_DIR --reference REF_RUN [--png FILE]
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics  # noqa: E402
from mpsflow_post.metrics import at  # noqa: E402

V_MAX, YC3 = metrics.HYSING_V_MAX, metrics.HYSING_YC3
T_SEED = 0.15


def seed_metrics(run):
    rs = io.stats(run)
    return {
        "rise": at(rs, "bubble_centroid_z", T_SEED) - at(rs, "bubble_centroid_z", 0.0),
        "area": at(rs, "area_ratio_water_oil", T_SEED),
        "lift": at(rs, "max_height_water", T_SEED) - at(rs, "max_height_water", 0.0),
        "t_end": rs["time"][-1],
    }


def main():
    out = Path(sys.argv[1])
    ref = Path(sys.argv[sys.argv.index("--reference") + 1])
    png = sys.argv[sys.argv.index("--png") + 1] if "--png" in sys.argv else None
    results = []
    for run in sorted(out.iterdir()):
        if not run.is_dir() or not (run / "stats.csv").exists():
            continue
        s = io.summary(run)
        parts = run.name.split("_", 2)
        r = {"run": run.name, "case": parts[0], "level": parts[1], "variant": parts[2]}
        r["wall"] = s["wall_seconds"] if s else float("nan")
        r["cg"] = s["cg_mean_iterations"] if s else float("nan")
        r["ok"] = s is not None
        if not io.stats(run):
            r["ok"] = False
            r["err"] = float("nan")
            results.append(r)
            continue
        if r["case"] == "hysing":
            rs = io.stats(run)
            t = rs["time"]
            v = max(rs["bubble_rise_velocity"])
            r["ok"] = r["ok"] and t[-1] >= 3.0 - 1e-9
            y3 = at(rs, "bubble_centroid_y", 3.0)
            r["e1"] = 100 * (v / V_MAX - 1)
            r["e2"] = 100 * (y3 / YC3 - 1)
            r["e3"] = float("nan")
            r["level"] = "h = 1/" + r["level"][1:]
        else:
            if not (ref / "stats.csv").exists():
                print(f"{run.name}: no reference run at {ref}, left out")
                continue
            m, mr = seed_metrics(run), seed_metrics(ref)
            r["ok"] = r["ok"] and m["t_end"] >= T_SEED - 1e-9
            r["e1"] = 100 * (m["rise"] / mr["rise"] - 1)
            r["e2"] = 100 * (m["area"] / mr["area"] - 1)
            r["e3"] = 100 * (m["lift"] / mr["lift"] - 1)
            r["level"] = f"d_p = {float(r['level']) * 1e3:g} mm"
        r["err"] = max(abs(r["e1"]), abs(r["e2"])) if r["ok"] else float("nan")
        results.append(r)
    for case in ("hysing", "seed"):
        rs = [r for r in results if r["case"] == case and r["ok"]]
        for r in rs:
            r["pareto"] = not any(
                (o["wall"] <= r["wall"] and o["err"] < r["err"])
                or (o["wall"] < r["wall"] and o["err"] <= r["err"])
                for o in rs
            )
    heads = {
        "hysing": ("V_max error", "y_c(3) error", ""),
        "seed": ("centroid rise error", "A/A0 error", "water lift error"),
    }
    for case in ("hysing", "seed"):
        rs = [r for r in results if r["case"] == case]
        if not rs:
            continue
        h = heads[case]
        cols = ["resolution", "variant", "wall [s]", "CG iterations", h[0], h[1]]
        if h[2]:
            cols.append(h[2])
        cols.append("Pareto")
        print(f"\n{case}:\n")
        print("| " + " | ".join(cols) + " |")
        print("|" + "---|" * len(cols))
        for r in rs:
            if not r["ok"]:
                cells = [r["level"], r["variant"], f"{r['wall']:.1f}", "", "stopped (see its .log)", ""]
                if h[2]:
                    cells.append("")
                cells.append("")
            else:
                cells = [r["level"], r["variant"], f"{r['wall']:.1f}", f"{r['cg']:.1f}",
                         f"{r['e1']:+.1f}%", f"{r['e2']:+.1f}%"]
                if h[2]:
                    cells.append(f"{r['e3']:+.1f}%")
                cells.append("yes" if r.get("pareto") else "")
            print("| " + " | ".join(cells) + " |")
    if png:
        from mpsflow_post import plots
        plt = plots.pyplot()

        fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
        titles = {
            "hysing": "Hysing test case 1: max(|V_max err|, |y_c(3) err|)",
            "seed": "water/oil at t = 0.15 s vs d_p = 2 mm: max(|rise err|, |A/A0 err|)",
        }
        markers = dict(zip(
            ["case", "higher_order", "ssor", "fast_sums", "tol_1e-5", "tol_1e-10", "no_shifting",
             "shifting", "preset_fast", "preset_accurate"],
            "osD^v<>h*P",
        ))
        for ax, case in zip(axes, ("hysing", "seed")):
            rs = [r for r in results if r["case"] == case and r["ok"]]
            levels = sorted({r["level"] for r in rs}, key=lambda s: s)
            colours = dict(zip(levels, ["tab:blue", "tab:orange", "tab:green", "tab:red"]))
            for r in rs:
                ax.scatter(r["wall"], max(r["err"], 0.05), marker=markers.get(r["variant"], "x"),
                           color=colours[r["level"]], s=40)
            front = sorted((r for r in rs if r.get("pareto")), key=lambda r: r["wall"])
            if front:
                ax.step([r["wall"] for r in front], [max(r["err"], 0.05) for r in front],
                        where="post", color="k", lw=1, label="Pareto front")
            for lv, c in colours.items():
                ax.scatter([], [], color=c, marker="o", label=lv)
            for v, m in markers.items():
                if any(r["variant"] == v for r in rs):
                    ax.scatter([], [], color="grey", marker=m, label=v)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("wall time [s]")
            ax.set_ylabel("error [%]")
            ax.set_title(titles[case], fontsize=9)
            ax.legend(fontsize=7)
            ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        print()
        plots.save(fig, png)


if __name__ == "__main__":
    main()
