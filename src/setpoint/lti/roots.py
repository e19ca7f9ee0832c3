"""Roots of polynomials and eigenvalues, cleaned the one way every result reports them."""

from __future__ import annotations

import numpy as np

CLUSTER_TOL = 1e-5   # relative: the least split of a multiple root that is merged


def cluster_roots(values, scale: float) -> list[tuple[complex, int]]:
    """Group numerically split copies of a multiple root: (mean, multiplicity).

    A k-fold root (Jordan block, or (s + 1)^3) comes back from eigvals/roots split
    into k values ~eps^(1/k)·scale apart (6e-6 for k = 3), so a fixed tolerance
    either misses triples or merges genuinely distinct doubles.  A value joins a
    group when every member stays within max(CLUSTER_TOL, 10·eps^(1/k))·scale of
    the new mean, k the new group size.  The mean of the split copies is accurate
    to rounding (the sum of roots is well conditioned), so it is what is reported."""
    eps = float(np.finfo(float).eps)
    groups: list[list[complex]] = []
    for z in sorted((complex(v) for v in values), key=lambda z: (z.real, z.imag)):
        for g in groups:
            k = len(g) + 1
            mean = (sum(g) + z) / k
            tol = max(CLUSTER_TOL, 10 * eps ** (1.0 / k)) * scale
            if all(abs(v - mean) <= tol for v in g + [z]):
                g.append(z)
                break
        else:
            groups.append([z])
    out = []
    for g in groups:
        c = complex(sum(g) / len(g))
        re = 0.0 if abs(c.real) < 1e-10 * scale else c.real
        im = 0.0 if abs(c.imag) < 1e-10 * scale else c.imag
        out.append((complex(re, im), len(g)))
    return sorted(out, key=lambda e: (e[0].real, e[0].imag))


def cleaned_roots(roots) -> list[complex]:
    """A multiple root ((s + 1)^3) comes back split by ~eps^(1/k): report the mean;
    an imaginary part at rounding level is 0."""
    scale = max([1.0] + [abs(complex(r)) for r in roots])
    cleaned = []
    for r, k in cluster_roots(roots, scale):
        if abs(r.imag) < 1e-10 * max(1.0, abs(r)):
            r = complex(r.real, 0.0)
        cleaned += [r] * k
    return cleaned


def polynomial_roots(coeffs) -> list[complex]:
    """Roots of a polynomial (descending coefficients), the trailing zero coefficients
    as exact roots at 0 (the ROV's pole at the origin stays exactly 0)."""
    c = np.trim_zeros(np.asarray(coeffs, dtype=float), "f")
    origin = 0
    while c.size > 1 and c[-1] == 0:
        c = c[:-1]
        origin += 1
    roots = list(np.roots(c)) if c.size > 1 else []
    return cleaned_roots(roots) + [0j] * origin


def sorted_roots(z) -> tuple[complex, ...]:
    """The order every result lists roots in: by real part, then imaginary part."""
    return tuple(sorted((complex(v) for v in z), key=lambda v: (round(v.real, 12), v.imag)))
