#!/usr/bin/env python3
"""Writes the bundled example pose tables (seeded, standard library only).

    python3 recordings/raw/make_examples.py

can_side_grasps.csv  40 pre-grasp poses around a chips can (radius 3.75 cm, height 23 cm,
                     object frame at the can's centre, z along its axis): the hand 8 cm from the
                     axis (sd 3 mm), from any direction around it, at a habitual height of 5 cm
                     above the centre (sd 1 cm), pointing at the axis with 3 degrees of noise.
                     Expected: `cylindrical-z` under both criteria.
box_face_grasps.csv  40 poses on one face of a cracker box (object frame at its centre): the hand
                     at x = 0.11 m (sd 3 mm), spread +-4 cm over the face, pointing along -x with
                     3 degrees of noise. Expected: `cartesian`.
"""
import math
import random

SEED = 20261212


def qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def axis_angle(axis, angle):
    s = math.sin(angle / 2)
    return (math.cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s)


def noise(rng, sd):
    v = [rng.gauss(0, sd) for _ in range(3)]
    n = math.sqrt(sum(x * x for x in v))
    if n == 0:
        return (1.0, 0.0, 0.0, 0.0)
    return axis_angle([x / n for x in v], n)


# Gripper z (approach) along the object's -x, fingers closing along y.
POINT_MINUS_X = axis_angle((0, 1, 0), -math.pi / 2)


def write(name, rows):
    with open(name, "w") as f:
        f.write("x,y,z,qw,qx,qy,qz\n")
        for r in rows:
            f.write(",".join(f"{v:.12g}" for v in r) + "\n")


def can(rng):
    rows = []
    for _ in range(40):
        theta = rng.uniform(-math.pi, math.pi)
        r = 0.08 + rng.gauss(0, 0.003)
        h = 0.05 + rng.gauss(0, 0.01)
        # Approach from direction theta: rotate the "pointing along -x from +x" pose by theta.
        q = qmul(axis_angle((0, 0, 1), theta), qmul(POINT_MINUS_X, noise(rng, math.radians(3))))
        rows.append((r * math.cos(theta), r * math.sin(theta), h) + q)
    return rows


def box(rng):
    rows = []
    for _ in range(40):
        p = (0.11 + rng.gauss(0, 0.003), rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04))
        q = qmul(POINT_MINUS_X, noise(rng, math.radians(3)))
        rows.append(p + q)
    return rows


if __name__ == "__main__":
    import os
    here = os.path.dirname(os.path.abspath(__file__))
    rng = random.Random(SEED)
    write(os.path.join(here, "can_side_grasps.csv"), can(rng))
    write(os.path.join(here, "box_face_grasps.csv"), box(rng))
