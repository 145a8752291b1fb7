#!/usr/bin/python3
"""Generates scene/spectral_tables.inc: the CIE 1931 2-degree colour-matching functions and the
RGB-to-spectrum basis the baker's dispersion uses (scene/spectrum.h, issue 14).

CIE data: the CIE 1931 standard observer at 5 nm, 380-780 nm, read from Debian's colord-data
package (/usr/share/colord/cmf/CIE1931-2deg-XYZ.cmf, the standard's tabulated values at 5 nm from
360 to 830 nm). Install it with `apt-get install colord-data`, or pass the file's path.

Basis: Mallett & Yuksel, "Spectral Primary Decomposition for Rendering with sRGB Reflectance"
(EGSR 2019), solved here for emission with an equal-energy white instead of their D65 reflectance:
three spectra B_r, B_g, B_b on the 5 nm grid with
  * B_r + B_g + B_b = 1 at every wavelength (RGB (1,1,1) is a flat spectrum),
  * 0 <= B_i <= 1 (bounded: every RGB in [0,1]^3 gives a spectrum in [0,1]),
  * the linear-sRGB colour of B_i (CIE 1931 CMFs through the IEC 61966-2-1 XYZ-to-sRGB matrix)
    equal to k_i e_i, k = the colour of the flat spectrum (each basis spectrum has the colour of
    its own primary only: sRGB's primaries with an equal-energy white),
minimising the roughness sum_i sum_l (B_i(l+1) - B_i(l))^2, their objective. A quadratic programme,
solved by ADMM (numpy). Deterministic.

Usage: /usr/bin/python3 tools/make_spectral_tables.py [CIE1931-2deg-XYZ.cmf] [OUT.inc]
Needs python3-numpy.
"""

import os
import sys

import numpy as np

LAMBDA_MIN, LAMBDA_MAX, STEP = 380, 780, 5
# IEC 61966-2-1 (sRGB), XYZ -> linear sRGB.
XYZ_TO_SRGB = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])


def read_cmf(path):
    text = open(path).read().split("BEGIN_DATA\n", 1)[1].split("END_DATA", 1)[0]
    rows = [[float(v) for v in line.split()] for line in text.strip().splitlines()]
    start = 360
    first = (LAMBDA_MIN - start) // STEP
    count = (LAMBDA_MAX - LAMBDA_MIN) // STEP + 1
    return np.array([r[first:first + count] for r in rows])  # 3 x count


def trapezoid_weights(n):
    w = np.full(n, float(STEP))
    w[0] = w[-1] = STEP / 2.0
    return w


def solve_basis(cmf):
    n = cmf.shape[1]
    w = trapezoid_weights(n)
    rgb = XYZ_TO_SRGB @ cmf  # 3 x n, the colour response (negative lobes included, as Mallett-Yuksel's XYZ)
    k = rgb @ w  # colour of the flat spectrum
    # Unknowns x = [B_r, B_g, B_b] (3n).
    a_eq, b_eq = [], []
    for l in range(n):  # partition of unity
        row = np.zeros(3 * n)
        row[[l, n + l, 2 * n + l]] = 1.0
        a_eq.append(row)
        b_eq.append(1.0)
    for i in range(2):  # colour of basis i is k_i e_i (B_b's follows: the three sum to k)
        for c in range(3):
            row = np.zeros(3 * n)
            row[i * n:(i + 1) * n] = rgb[c] * w
            a_eq.append(row)
            b_eq.append(k[c] if c == i else 0.0)
    a_eq, b_eq = np.array(a_eq), np.array(b_eq)
    d = np.zeros((n - 1, n))
    for l in range(n - 1):
        d[l, l], d[l, l + 1] = -1.0, 1.0
    h = np.kron(np.eye(3), d.T @ d)
    norms = np.linalg.norm(a_eq, axis=1)  # rows of unit length: SLSQP's conditioning
    a_eq, b_eq = a_eq / norms[:, None], b_eq / norms

    def f(x):
        return x @ h @ x

    def g(x):
        return 2.0 * h @ x

    # ADMM on the quadratic programme (the OSQP splitting: Stellato et al. 2020), constraints
    # l <= C x <= u with C = [A_eq; I]; dense, 3n unknowns.
    m = len(b_eq)
    cmat = np.vstack([a_eq, np.eye(3 * n)])
    lo = np.concatenate([b_eq, np.zeros(3 * n)])
    hi = np.concatenate([b_eq, np.ones(3 * n)])
    rho, sigma, alpha = np.concatenate([np.full(m, 1e3), np.full(3 * n, 1.0)]), 1e-6, 1.6
    kkt = np.linalg.inv(2.0 * h + sigma * np.eye(3 * n) + cmat.T @ (rho[:, None] * cmat))
    x = np.full(3 * n, 1.0 / 3.0)
    z = cmat @ x
    y = np.zeros_like(z)
    for it in range(200000):
        xt = kkt @ (sigma * x + cmat.T @ (rho * z - y))
        zt = cmat @ xt
        x = alpha * xt + (1.0 - alpha) * x
        zr = alpha * zt + (1.0 - alpha) * z
        z = np.clip(zr + y / rho, lo, hi)
        y = y + rho * (zr - z)
        if it % 1000 == 0 and np.abs(cmat @ x - z).max() < 1e-11 and np.abs(a_eq @ x - b_eq).max() < 1e-11:
            break
    print(f"basis: ADMM stopped after {it + 1} iterations", file=sys.stderr)
    res_x = x
    x = np.clip(res_x.reshape(3, n), 0.0, 1.0)
    x /= x.sum(axis=0)
    err = np.abs(a_eq @ x.ravel() - b_eq).max()
    print(f"basis: roughness {f(x.ravel()):.6g}, largest constraint residual {err:.3g}", file=sys.stderr)
    return x


def main():
    cmf_path = sys.argv[1] if len(sys.argv) > 1 else "/usr/share/colord/cmf/CIE1931-2deg-XYZ.cmf"
    out = sys.argv[2] if len(sys.argv) > 2 else os.path.join(os.path.dirname(__file__), "..", "scene", "spectral_tables.inc")
    cmf = read_cmf(cmf_path)
    basis = solve_basis(cmf)

    def arr(name, values):
        body = ",\n".join("    " + ", ".join(f"{v:.9g}" for v in values[i:i + 8]) for i in range(0, len(values), 8))
        return f"inline constexpr double {name}[kSpectralTableSize] = {{\n{body}}};\n"

    with open(out, "w") as f:
        f.write("// Generated by tools/make_spectral_tables.py; do not edit. See that script for the sources:\n")
        f.write("// CIE 1931 2-degree colour-matching functions (the standard's 5 nm table) and the\n")
        f.write("// Mallett-Yuksel-style RGB basis spectra for an equal-energy white.\n")
        f.write(f"inline constexpr double kSpectralTableMinNm = {LAMBDA_MIN};\n")
        f.write(f"inline constexpr double kSpectralTableStepNm = {STEP};\n")
        f.write(f"inline constexpr int kSpectralTableSize = {cmf.shape[1]};\n")
        for name, values in (("kCieX", cmf[0]), ("kCieY", cmf[1]), ("kCieZ", cmf[2]),
                             ("kBasisR", basis[0]), ("kBasisG", basis[1]), ("kBasisB", basis[2])):
            f.write(arr(name, list(values)))


if __name__ == "__main__":
    main()
