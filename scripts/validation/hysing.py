"""Hysing et al. (2009) test case 1 metrics of hysing_2d runs, against the reference of
../shared/reference/validation.md (TP2D):

- V_max: the maximum of the rise velocity V_c (mean vertical velocity of the bubble's
  particles, stats.csv) and its time; also the maximum of the centroid velocity
  dy_c/dt over windows of 0.1 s (the same quantity with the particle jitter filtered out:
  for a fixed set of particles the mean velocity is the centroid's velocity);
- y_c(3): the centroid height at t = 3;
- c_min: the minimum circularity c = pi d_a / P_b over the snapshots, where the bubble's
  outline is the 0.5 contour of its Shepard-smoothed colour function (Wendland-like kernel of
  radius 2 d_p sampled on a grid of d_p / 4), P_b that contour's length and d_a the diameter
  of the circle with the contour's area ("raw"); and the same of the outline with its
  particle-scale roughness filtered out ("filtered": the outline's coordinates as functions of
  its arclength keep their Fourier modes of wavelength >= CUTOFF d_p, see
  `filtered_circularity`). Both are also
  printed for the initial circle, whose outline of lattice particles is stepped.

usage: python3 scripts/validation/hysing.py RUN_DIR [RUN_DIR ...]
"""
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/: mpsflow_post
from mpsflow_post import io, metrics  # noqa: E402

V_MAX, YC3, C_MIN = metrics.HYSING_V_MAX, metrics.HYSING_YC3, metrics.HYSING_C_MIN
WINDOW = 0.1
# Shortest wavelength (in d_p) of the outline's Fourier modes kept by the filtered circularity.
CUTOFF = 4.0


def outline(path, bubble, dp):
    """The bubble's outline in one snapshot: (time, closed polyline of the 0.5 contour of
    its smoothed colour), the line None without h5py/contourpy or without a contour."""
    try:
        import contourpy
        import h5py  # noqa: F401 (io.Snapshot reads with it)
        import numpy as np
    except ImportError:
        return None, None
    h = io.Snapshot(path, ("position", "fluid"))
    t, x, fl = h.time, h.position, h.fluid
    fluid = fl >= 0
    x, inb = x[fluid], fl[fluid] == bubble
    b = x[inb]
    pad = 3 * dp
    lo = b.min(axis=0) - pad
    hi = b.max(axis=0) + pad
    near = np.all((x > lo - 2 * dp) & (x < hi + 2 * dp), axis=1)
    x, inb = x[near], inb[near]
    h_ = dp / 4
    nx = int(math.ceil((hi[0] - lo[0]) / h_)) + 1
    ny = int(math.ceil((hi[1] - lo[1]) / h_)) + 1
    num = np.zeros((ny, nx))
    den = np.zeros((ny, nx))
    radius = 2 * dp
    ix0 = np.rint((x[:, 0] - lo[0]) / h_).astype(int)
    iy0 = np.rint((x[:, 1] - lo[1]) / h_).astype(int)
    reach = int(math.ceil(radius / h_))
    for oy in range(-reach, reach + 1):
        for ox in range(-reach, reach + 1):
            ix, iy = ix0 + ox, iy0 + oy
            ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
            gx = lo[0] + ix[ok] * h_
            gy = lo[1] + iy[ok] * h_
            r = np.hypot(gx - x[ok, 0], gy - x[ok, 1]) / radius
            w = np.where(r < 1, (1 - r) ** 4 * (1 + 4 * r), 0.0)
            np.add.at(den, (iy[ok], ix[ok]), w)
            np.add.at(num, (iy[ok], ix[ok]), w * inb[ok])
    colour = np.where(den > 0, num / np.maximum(den, 1e-300), 0.0)
    gx = lo[0] + np.arange(nx) * h_
    gy = lo[1] + np.arange(ny) * h_
    lines = contourpy.contour_generator(gx, gy, colour).lines(0.5)
    if not lines:
        return t, None
    return t, max(lines, key=len)


def circularity(xs, ys):
    """pi d_a / P_b of a closed polyline (first point repeated at the end)."""
    import numpy as np
    perimeter = np.hypot(np.diff(xs), np.diff(ys)).sum()
    area = 0.5 * abs(np.dot(xs[:-1], ys[1:]) - np.dot(xs[1:], ys[:-1]))
    return math.pi * 2 * math.sqrt(area / math.pi) / perimeter


def filtered_circularity(line, dp, cutoff=CUTOFF):
    """Circularity of the outline with its particle-scale roughness filtered out: x(s) and
    y(s), sampled at 4096 points evenly in arclength s along the closed outline of length L,
    keep their Fourier modes of wavelength L / n >= cutoff d_p (an ideal low-pass: a smooth
    closed curve's lower modes, a circle's included, are kept unchanged)."""
    import numpy as np
    seg = np.hypot(*np.diff(line, axis=0).T)
    s = np.append(0.0, np.cumsum(seg))
    length = s[-1]
    m = 4096
    sg = np.arange(m) * length / m
    z = np.interp(sg, s, line[:, 0]) + 1j * np.interp(sg, s, line[:, 1])
    n_keep = int(length / (cutoff * dp))
    f = np.fft.fft(z)
    k = np.fft.fftfreq(m, 1.0 / m)
    f[np.abs(k) > n_keep] = 0
    zf = np.fft.ifft(f)
    fx, fy = np.append(zf.real, zf.real[0]), np.append(zf.imag, zf.imag[0])
    return circularity(fx, fy)


def main():
    for run in sys.argv[1:]:
        run = Path(run)
        case = io.case(run)
        dp = io.spacing(case)
        bubble = io.fluid_index(case, "bubble")
        s = io.stats(run)
        t, v, y = s["time"], s["bubble_rise_velocity"], s["bubble_centroid_y"]
        k = max(range(len(v)), key=lambda i: v[i])
        k3 = metrics.nearest(t, 3.0)

        def yc(tt):
            return metrics.first_at_or_after(t, y, tt)

        vs, ts = 0.0, 0.0
        tt = WINDOW / 2
        while tt + WINDOW / 2 <= t[-1]:
            vv = (yc(tt + WINDOW / 2) - yc(tt - WINDOW / 2)) / WINDOW
            if vv > vs:
                vs, ts = vv, tt
            tt += 0.01
        circ = []  # (t, raw, filtered) per snapshot
        for snap in io.snapshot_paths(run):
            tc, line = outline(snap, bubble, dp)
            if line is not None:
                circ.append((tc, circularity(line[:, 0], line[:, 1]), filtered_circularity(line, dp)))
        cmin = ""
        if circ:
            raw, traw = min((c[1], c[0]) for c in circ)
            f, tf = min((c[2], c[0]) for c in circ)
            cmin = (f", c_min raw {raw:.4f} at t = {traw:.2f} ({100 * (raw / C_MIN - 1):+.1f}%), "
                    f"filtered {f:.4f} at t = {tf:.2f} ({100 * (f / C_MIN - 1):+.1f}%)")
            c0 = min(circ, key=lambda c: c[0])
            cmin += f"; on the initial circle raw {c0[1]:.4f}, filtered {c0[2]:.4f}"
        print(f"h = 1/{1 / dp:.0f}: V_max {v[k]:.4f} at t = {t[k]:.3f} ({100 * (v[k] / V_MAX - 1):+.1f}%), "
              f"{WINDOW} s window {vs:.4f} at t = {ts:.2f} ({100 * (vs / V_MAX - 1):+.1f}%), "
              f"y_c({t[k3]:.2f}) = {y[k3]:.4f} ({100 * (y[k3] / YC3 - 1):+.1f}%){cmin}")


if __name__ == "__main__":
    main()
