"""Accuracy of the cooperative Kalman filter in the closed loop, `paper` / `proposed`.

Run: ``.venv/bin/python benchmarks/filter_accuracy.py [--seeds 20]``. Prints the median angle
between the estimated and the true gradient at the formation centre (where |∇z| > 0.05), and
the median and RMS error of the value estimate against the sensor noise, over every step after
the first ten of each episode.
"""

from __future__ import annotations

import argparse

import numpy as np

import fieldseek as fs

#: Steps skipped at the start of each episode (the filter's prior is still dominant).
BURN_IN = 10
#: Gradients weaker than this are left out of the angle statistics (concentration / length).
STRONG_GRADIENT = 0.05


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    sc = fs.load_scenario("paper").with_overrides({"estimation.method": "paper"})
    angles, errors = [], []
    for seed in range(args.seeds):
        res = fs.run_episode(sc, seed=seed)
        g, gt = res.gradient_estimate[BURN_IN:], res.gradient_true[BURN_IN:]
        strong = np.linalg.norm(gt, axis=1) > STRONG_GRADIENT
        cos = np.sum(g[strong] * gt[strong], axis=1) / (
            np.linalg.norm(g[strong], axis=1) * np.linalg.norm(gt[strong], axis=1))
        angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
        errors.append(np.abs(res.value_estimate - res.value_true)[BURN_IN:])
    a, v = np.concatenate(angles), np.concatenate(errors)
    print(f"paper / proposed, {args.seeds} seeds x {sc.run.steps} steps")
    print(f"  gradient angle error where |grad z| > {STRONG_GRADIENT}: median {np.median(a):.2f}°, "
          f"90th percentile {np.percentile(a, 90):.1f}° ({a.size} steps)")
    print(f"  value error: median {np.median(v):.4f}, RMS {np.sqrt(np.mean(v**2)):.4f} "
          f"(sensor noise std {sc.robots.noise_std})")


if __name__ == "__main__":
    main()
