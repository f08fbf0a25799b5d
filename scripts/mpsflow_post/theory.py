"""Reference results of linear theory (numpy only)."""
import math

import numpy as np


def bessel_i(nu, x):
    """Modified Bessel function of the first kind I_nu(x), integer nu, x > 0:
    (1 / pi) int_0^pi exp(x cos t) cos(nu t) dt (trapezoid on 4001 points: 1e-12)."""
    t = np.linspace(0.0, math.pi, 4001)
    return float(np.trapezoid(np.exp(x * np.cos(t)) * np.cos(nu * t), t) / math.pi)


def bessel_k(nu, x):
    """Modified Bessel function of the second kind K_nu(x), integer nu, x > 0:
    int_0^inf exp(-x cosh t) cosh(nu t) dt (the integrand is below 1e-300 past t = 8 + ln(1/x))."""
    t = np.linspace(0.0, 8.0 + math.log(max(1.0, 1.0 / x)) + 3.0, 20001)
    return float(np.trapezoid(np.exp(-x * np.cosh(t)) * np.cosh(nu * t), t))


def rayleigh_plateau_rate(x, radius, sigma, rho_in, rho_out):
    """Growth rate [1/s] of the axisymmetric mode of wavenumber k = x / R of an inviscid
    liquid thread of radius R and density rho_in in an inviscid liquid of density rho_out
    (Chandrasekhar 1961; Tomotika 1935 at low Ohnesorge number):
    omega^2 = sigma / R^3 x (1 - x^2) I1 K1 / (rho_in I0 K1 + rho_out K0 I1), zero for x >= 1."""
    if x >= 1.0:
        return 0.0
    i0, i1 = bessel_i(0, x), bessel_i(1, x)
    k0, k1 = bessel_k(0, x), bessel_k(1, x)
    w2 = sigma / radius ** 3 * x * (1 - x * x) * i1 * k1 / (rho_in * i0 * k1 + rho_out * k0 * i1)
    return math.sqrt(w2)
