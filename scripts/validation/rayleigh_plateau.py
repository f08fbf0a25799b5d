"""Rayleigh-Plateau break-up of a water thread in oil (docs/validation/rayleigh-plateau.md).

  python3 scripts/validation/rayleigh_plateau.py case OUT.toml [--eps E] [--radius-dp N]
      writes the case: cases/thread_water_oil_3d.toml's fluids on a fully periodic box whose
      period along z is the wavelength of kR = 0.70 (near the fastest mode) in whole hcp
      periods, the thread's radius R (1 + eps cos kz) set layer by layer (one cylinder per
      lattice layer), 3.75 R of oil around it, zero velocity.
  python3 scripts/validation/rayleigh_plateau.py analyse RUN [--png FILE]
      the mode's amplitude a(t) over the snapshots: |sum_l n_l e^(i k z_l)| / sum_l n_l over
      the water particles n_l of each lattice layer l (r^2 ~ 1 + 2 eps cos kz gives a = eps),
      the growth rate omega of a least-squares fit a0 cosh(omega t) (a thread released at
      rest: the growing and the decaying mode in equal parts) while a <= A_FIT, against the
      two-fluid inviscid rate (mpsflow_post.theory), and the break-up: the first snapshot
      with a layer of no water particle.
"""
import argparse
import math
import sys
import tomllib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, theory  # noqa: E402

A_FIT = 0.3  # the fit's upper amplitude: below it the mode is close to linear
BASE = io.REPO / "cases" / "thread_water_oil_3d.toml"


def make_case(out, eps, radius_dp):
    base = tomllib.loads(BASE.read_text())
    dp = base["particles"]["spacing"]
    radius = radius_dp * dp
    layer = math.sqrt(2 / 3) * dp  # hcp layer height; a period is two layers
    period_y = math.sqrt(3) * dp  # hcp period across (two rows)
    n_layers = 2 * round(2 * math.pi * radius / 0.70 / (2 * layer))
    length = n_layers * layer
    width_x = 2 * round(3.75 * radius / dp) * dp
    width_y = 2 * round(3.75 * radius / period_y) * period_y
    k = 2 * math.pi / length
    cx, cy = width_x / 2, width_y / 2
    lines = [
        "# Rayleigh-Plateau: scripts/validation/rayleigh_plateau.py case "
        f"--eps {eps} --radius-dp {radius_dp}",
        "version = 1", 'name = "rayleigh_plateau_3d"', "dim = 3", "",
        "[domain]", "lo = [0.0, 0.0, 0.0]", f"hi = [{width_x!r}, {width_y!r}, {length!r}]",
        "periodic = [true, true, true]", "",
        "[particles]", f"spacing = {dp!r}", 'lattice = "hcp"', "",
        "[physics]", "gravity = [0.0, 0.0, 0.0]", "",
    ]
    for f in base["fluid"]:
        lines += ["[[fluid]]"] + [f"{key} = {val!r}".replace("'", '"') for key, val in f.items()]
        lines.append("")
    lines += ["[[region]]", 'fluid = "oil"', 'shape = "box"', "lo = [0.0, 0.0, 0.0]",
              f"hi = [{width_x!r}, {width_y!r}, {length!r}]", ""]
    for ly in range(n_layers):
        z = (ly + 0.5) * layer
        r = radius * (1 + eps * math.cos(k * z))
        lines += ["[[region]]", 'fluid = "water"', 'shape = "cylinder"',
                  f"center = [{cx!r}, {cy!r}, {ly * layer!r}]", f"radius = {r!r}",
                  f"height = {layer!r}", ""]
    lines += ["[walls]", "faces = []", "", "[time]", "end = 0.4", "dt_max = 1.0e-3", "",
              "[output]", "interval = 0.005", ""]
    Path(out).write_text("\n".join(lines))
    print(f"{out}: R = {radius * 1e3:.2f} mm ({radius_dp} d_p), lambda = {length * 1e3:.3f} mm "
          f"(kR = {k * radius:.4f}), box {width_x * 1e3:.2f} x {width_y * 1e3:.2f} mm, eps = {eps}")


def amplitudes(run):
    c = io.case(run)
    water = io.fluid_index(c, "water")
    length = c["domain"]["hi"][2] - c["domain"]["lo"][2]
    layer = io.layer_height(c)
    n_layers = round(length / layer)
    k = 2 * math.pi / length
    zc = (np.arange(n_layers) + 0.5) * layer
    phase = np.exp(1j * k * zc)
    t, a, neck = [], [], []
    for h in io.snapshots(run, ("position", "fluid")):
        z = np.mod(h.position[h.fluid == water, 2], length)
        n = np.bincount(np.minimum((z / layer).astype(int), n_layers - 1), minlength=n_layers)
        t.append(h.time)
        a.append(abs(np.sum(n * phase)) / n.sum())
        neck.append(n.min() / n.mean())
    return c, np.array(t), np.array(a), np.array(neck)


def fit_cosh(t, a):
    """omega and a0 of the least-squares fit a0 cosh(omega t)."""
    best = None
    for w in np.linspace(0.5, 60.0, 11900):
        ch = np.cosh(w * t)
        a0 = float(np.dot(ch, a) / np.dot(ch, ch))
        r = float(np.sum((a0 * ch - a) ** 2))
        if best is None or r < best[0]:
            best = (r, w, a0)
    return best[1], best[2]


def analyse(run, png):
    c, t, a, neck = amplitudes(run)
    fl = {f["name"]: f for f in c["fluid"]}
    w, o = fl["water"], fl["oil"]
    sigma = abs(w["surface_tension"] - o["surface_tension"])  # Antonoff, as the case's default
    for itf in c.get("interface", []):
        if sorted(itf["fluids"]) == ["oil", "water"]:
            sigma = itf["tension"]
    dp = io.spacing(c)
    length = c["domain"]["hi"][2]
    n_w = io.snapshots(run, ("fluid",))
    first = next(n_w)
    n_water = int(np.sum(first.fluid == io.fluid_index(c, "water")))
    radius = math.sqrt(n_water * io.particle_volume(c) / (math.pi * length))
    x = 2 * math.pi / length * radius
    ref = theory.rayleigh_plateau_rate(x, radius, sigma, w["density"], o["density"])
    m = a <= A_FIT
    last = np.argmax(~m) if (~m).any() else len(a)
    omega, a0 = fit_cosh(t[:last], a[:last])
    broken = np.nonzero(neck == 0.0)[0]
    print(f"{run}: R = {radius * 1e3:.3f} mm ({radius / dp:.2f} d_p, from the water's volume), "
          f"kR = {x:.4f}, sigma = {sigma} N/m")
    print(f"  amplitude a: {a[0]:.4f} at t = 0, fit while a <= {A_FIT} over "
          f"t = 0-{t[last - 1]:.3f} s ({last} snapshots): a0 = {a0:.4f}")
    print(f"  growth rate {omega:.2f} 1/s against {ref:.2f} (two-fluid inviscid): "
          f"{100 * (omega / ref - 1):+.1f}%")
    if broken.size:
        print(f"  break-up: first layer without water at t = {t[broken[0]]:.3f} s")
    else:
        print(f"  no break-up by t = {t[-1]:.3f} s (thinnest layer {neck.min():.2f} of the mean)")
    if png:
        from mpsflow_post import plots
        plt = plots.pyplot()
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.semilogy(t, a, "o", ms=3, label="mpsflow")
        tt = np.linspace(0, t[-1], 200)
        ax.semilogy(tt, a0 * np.cosh(ref * tt), "-", label=f"theory, omega = {ref:.1f}/s")
        ax.semilogy(tt, a0 * np.cosh(omega * tt), "--", label=f"fit, omega = {omega:.1f}/s")
        ax.axhline(A_FIT, color="grey", lw=0.5)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("mode amplitude")
        ax.set_ylim(0.5 * a.min(), 2.0)
        ax.legend()
        plots.save(fig, png)
    return omega, ref


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    mk = sub.add_parser("case")
    mk.add_argument("out")
    mk.add_argument("--eps", type=float, default=0.1)
    mk.add_argument("--radius-dp", type=float, default=4.0)
    an = sub.add_parser("analyse")
    an.add_argument("run")
    an.add_argument("--png")
    args = ap.parse_args()
    if args.cmd == "case":
        make_case(args.out, args.eps, args.radius_dp)
    else:
        analyse(args.run, args.png)


if __name__ == "__main__":
    main()
