"""Rise velocity of a seed-case bubble against the spherical-cap correlation
(docs/validation/seed-cases.md): a 24 mm air bubble in water or silicone oil has
Eo = rho g d_e^2 / sigma of 80-270, the spherical-cap regime, where

  U_inf = 0.711 sqrt(g d_e)                          (Davies & Taylor 1950; Clift, Grace &
                                                      Weber 1978, eq. 8-1: Eo >= 40, Re >= 150)
  U / U_inf = 1.13 exp(-d_e / D)                     (wall effect in a tube of diameter D,
                                                      Clift et al. 1978 after Wallis 1969,
                                                      for 0.125 <= d_e / D <= 0.6)

and the liquid's viscosity lowers U by the factor of Joseph's (2003) viscous potential flow,
U / sqrt(g D_c) = (sqrt(2)/3) (1 + 32 nu^2 / (g D_c^3))^(1/2) - (8/3) nu / sqrt(g D_c^3),
over its inviscid value, with the cap's diameter of curvature D_c = 2 (1.5 * 0.711)^2 d_e
(the cap that gives Davies & Taylor's 0.711). The tank is square: D is taken between its
width (inscribed circle) and the diameter of the circle of equal area, 2 W / sqrt(pi).

The simulated velocity is the centroid's mean rise velocity over the free rise: from half an
equivalent diameter above the release until the centroid is one equivalent diameter below
the top of the liquid the bubble starts in (the water/oil interface in bubble_water_oil).

usage: python3 scripts/validation/rise_velocity.py RUN_DIR [RUN_DIR ...]
"""
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io  # noqa: E402


def inside(region, x):
    shape = region.get("shape", "box")
    if shape == "box":
        return all(lo <= xi <= hi for lo, hi, xi in zip(region["lo"], region["hi"], x))
    return False


def crossing(t, z, level):
    """First time the series z passes level (linear interpolation), or None."""
    for k in range(1, len(t)):
        if z[k - 1] < level <= z[k]:
            return t[k - 1] + (t[k] - t[k - 1]) * (level - z[k - 1]) / (z[k] - z[k - 1])
    return None


def main(runs):
    print("| run | liquid | Eo | Re | free rise (centroid z) [mm] | simulated [m/s] | "
          "U_inf [m/s] | wall-corrected U [m/s] | simulated / corrected |")
    print("|---|---|---|---|---|---|---|---|---|")
    for run in map(Path, runs):
        case = io.case(run)
        g = io.gravity(case)
        fluids = {f["name"]: f for f in case["fluid"]}
        regions = case["region"]
        sphere = next(r for r in regions if r.get("shape") in ("sphere", "hemisphere"))
        # The volume-equivalent diameter (a hemisphere holds half its sphere's volume).
        half = 0.5 if sphere["shape"] == "hemisphere" else 1.0
        d_e = 2.0 * sphere["radius"] * half ** (1 / 3)
        centre = sphere["center"]
        # The liquid the bubble starts in: the last box region holding the sphere's centre.
        box = [r for r in regions if r is not sphere and inside(r, centre)][-1]
        liquid = fluids[box["fluid"]]
        rho, nu, sigma = liquid["density"], liquid["viscosity"], liquid["surface_tension"]
        surface = box["hi"][-1]
        width = case["domain"]["hi"][0] - case["domain"]["lo"][0]

        u_inf = 0.711 * math.sqrt(g * d_e)
        d_c = 2.0 * (1.5 * 0.711) ** 2 * d_e
        a = nu / math.sqrt(g * d_c**3)
        viscous = (math.sqrt(2) / 3 * math.sqrt(1 + 32 * a * a) - 8 / 3 * a) / (math.sqrt(2) / 3)
        u_inf *= viscous
        walls = [1.13 * math.exp(-d_e / dd) if d_e / dd >= 0.125 else 1.0
                 for dd in (width, 2 * width / math.sqrt(math.pi))]
        u_lo, u_hi = (u_inf * min(walls), u_inf * max(walls))

        s = io.stats(run)
        t, zc = s["time"], s[io.centroid_key(s)]
        z0, z1 = zc[0] + 0.5 * d_e, surface - d_e
        t0, t1 = crossing(t, zc, z0), crossing(t, zc, z1)
        eo = rho * g * d_e**2 / sigma
        u_sim, ratio = None, ""
        if z1 <= z0:
            sim = "(no free rise: the layer is shallower than 1.5 d_e above the release)"
        elif t0 is None or t1 is None:
            sim = "(the run ends before the centroid reaches the end of the free rise)"
        else:
            u_sim = (z1 - z0) / (t1 - t0)
            sim = f"{u_sim:.3f} (t = {t0:.3f}-{t1:.3f} s)"
        re = (u_sim or u_inf) * d_e / nu
        if u_sim is not None:
            ratio = f"{u_sim / u_hi - 1:+.0%} .. {u_sim / u_lo - 1:+.0%}"
        print(f"| {run.name} | {box['fluid']} | {eo:.0f} | {re:.0f} | "
              f"{z0 * 1e3:.0f} -> {z1 * 1e3:.0f} | {sim} | {u_inf:.3f} (viscous factor "
              f"{viscous:.3f}) | {u_lo:.3f}-{u_hi:.3f} | {ratio} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
