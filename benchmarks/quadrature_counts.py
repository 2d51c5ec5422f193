"""The fewest quadrature nodes per emitter that keep the ColorChecker within ΔE2000 0.1 under each lamp.

    python benchmarks/quadrature_counts.py [--counts 20 24 26 28 30 32]

For each lamp: the largest ΔE2000 over the 24 patches (a Lambertian plane lit head-on, as in
reports/colour_accuracy.md) at each node count against the 1 nm reference, and the first count
whose error is within 0.1.
"""

import argparse

from spectral_phong import report
from spectral_phong.colorimetry import delta_e_2000

TOLERANCE = 0.1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[20, 24, 26, 28, 30, 32])
    args = parser.parse_args()
    for lamp in report.CONVERGENCE_LAMPS:
        reference, white = report.patch_xyz(lamp, "reference"), report._white(lamp)
        errors = [(count, float(delta_e_2000(report.patch_xyz(lamp, "quadrature", {"samples": count}), reference, white).max()))
                  for count in args.counts]
        first = next((count for count, error in errors if error <= TOLERANCE), None)
        print(f"{lamp:<7} first ≤ {TOLERANCE}: {first}   " + "  ".join(f"{count}: {error:.3f}" for count, error in errors))


if __name__ == "__main__":
    main()
