#!/usr/bin/env python3
"""Writes the demonstrations in tasks/demos/*.csv: time series of perceived situations (the iOA
memory's F1 input) for six tasks, with natural variation drawn from a fixed seed.

Each row: t (s), moving object, aimed object, dx dy dz (m, moving relative to aimed),
roll pitch yaw (rad, the moving object's inclination), action. A demonstration is a sequence of
procedures; each procedure lasts 1.2 to 2 s, sampled at 5 Hz.
Run from the repository root:  python3 tasks/demos/gen_demos.py
"""
import csv
import math
import os
import random

OUT = os.path.dirname(os.path.abspath(__file__))

TASKS = {
    # name: (moving, aimed, [(action, start rel, end rel, start incl, end incl), ...])
    "pour": ("red bottle", "bowl", [
        ("grasp", (0.05, -0.17, 0.08), (0.05, -0.17, 0.08), (0, 0, 0), (0, 0, 0)),
        ("move", (0.05, -0.17, 0.08), (0.0, -0.03, 0.20), (0, 0, 0), (0, 0, 0)),
        ("pour", (0.0, -0.03, 0.20), (0.0, -0.03, 0.20), (0, 0, 0), (1.9, 0, 0)),
        ("put down", (0.0, -0.03, 0.20), (0.05, -0.17, 0.08), (1.9, 0, 0), (0, 0, 0)),
    ]),
    "toast": ("bread", "toaster", [
        ("grasp", (-0.05, 0.20, -0.05), (-0.05, 0.20, -0.05), (0, 0, 0), (0, 0, 0)),
        ("move", (-0.05, 0.20, -0.05), (0.0, 0.0, 0.15), (0, 0, 0), (0, 0, 1.57)),
        ("put down", (0.0, 0.0, 0.15), (0.0, 0.0, 0.03), (0, 0, 1.57), (0, 0, 1.57)),
        ("push down", (0.0, 0.0, 0.03), (0.0, 0.0, -0.02), (0, 0, 1.57), (0, 0, 1.57)),
    ]),
    "water-flowers": ("watering pot", "flowerpot", [
        ("grasp", (0.10, 0.25, 0.02), (0.10, 0.25, 0.02), (0, 0, 0), (0, 0, 0)),
        ("move", (0.10, 0.25, 0.02), (0.0, 0.12, 0.20), (0, 0, 0), (0, 0, 0)),
        ("tilt", (0.0, 0.12, 0.20), (0.0, 0.12, 0.20), (0, 0, 0), (0, 0.9, 0)),
        ("put down", (0.0, 0.12, 0.20), (0.10, 0.25, 0.02), (0, 0.9, 0), (0, 0, 0)),
    ]),
    "toy-in-box": ("toy", "box", [
        ("grasp", (0.15, -0.10, -0.05), (0.15, -0.10, -0.05), (0, 0, 0), (0, 0, 0)),
        ("move", (0.15, -0.10, -0.05), (0.0, 0.0, 0.18), (0, 0, 0), (0, 0, 0)),
        ("put down", (0.0, 0.0, 0.18), (0.0, 0.0, 0.02), (0, 0, 0), (0, 0, 0)),
    ]),
    "bread-on-dish": ("bread", "dish", [
        ("grasp", (-0.12, -0.15, 0.02), (-0.12, -0.15, 0.02), (0, 0, 0), (0, 0, 0)),
        ("move", (-0.12, -0.15, 0.02), (0.0, 0.0, 0.12), (0, 0, 0), (0, 0, 0)),
        ("put down", (0.0, 0.0, 0.12), (0.0, 0.0, 0.02), (0, 0, 0), (0, 0, 0)),
    ]),
    "toy-on-dish": ("toy", "dish", [
        ("grasp", (0.08, 0.18, 0.03), (0.08, 0.18, 0.03), (0, 0, 0), (0, 0, 0)),
        ("move", (0.08, 0.18, 0.03), (0.0, 0.0, 0.15), (0, 0, 0), (0, 0, 0)),
        ("put down", (0.0, 0.0, 0.15), (0.0, 0.0, 0.03), (0, 0, 0), (0, 0, 0)),
    ]),
}


def lerp(a, b, s):
    return [x + (y - x) * s for x, y in zip(a, b)]


def main():
    rng = random.Random(2026)
    for name, (moving, aimed, procedures) in TASKS.items():
        path = os.path.join(OUT, f"{name}.csv")
        t = 0.0
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", "moving", "aimed", "dx", "dy", "dz", "roll", "pitch", "yaw", "action"])
            offset = [rng.uniform(-0.03, 0.03) for _ in range(3)]
            for action, r0, r1, i0, i1 in procedures:
                n = rng.randint(6, 10)
                for k in range(n):
                    s = k / (n - 1)
                    s = s * s * (3 - 2 * s)
                    rel = [v + o + rng.gauss(0, 0.005) for v, o in zip(lerp(r0, r1, s), offset)]
                    inc = [v + rng.gauss(0, 0.02) for v in lerp(i0, i1, s)]
                    w.writerow([f"{t:.2f}", moving, aimed] + [f"{v:.4f}" for v in rel + inc] + [action])
                    t += 0.2
        print(path)


if __name__ == "__main__":
    main()
