#!/usr/bin/env python3
"""Single-joint model of Rapier's acceleration-based joint motor, for `substep_lead` in
robot/sim/src/sim_arm.rs: how far a servo on n substeps strays from the same servo on 4 while
it follows a trajectory, with the trajectory sampled t_shift earlier, and the best shift found
by search next to (h/2)(1/n - 1/4).

Per substep of dt = h/n, with the target (x_t, v_t) held for the whole step of h (the arm sets
it once per step), Rapier's motor constraint (stiffness k, damping d, one PGS pass) gives
    v+ = (v + dt·k·(x_t − x) + D·v_t) / (1 + D),  D = dt²·k + dt·d;  x+ = x + dt·v+.

Run: .venv/bin/python scripts/substep_lead_model.py   (numpy only)
"""
import numpy as np

H = 1 / 240  # the scenes' step (s)
K, D = 50000.0, 450.0  # ArmGains::default(): stiffness (1/s²), damping (1/s)


def move(t, duration, amplitude):
    """A quintic rest-to-rest move: position and velocity at time t."""
    s = np.clip(t / duration, 0, 1)
    pos = amplitude * (10 * s**3 - 15 * s**4 + 6 * s**5)
    vel = amplitude * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    return pos, vel


def follow(n, shift, duration, amplitude, steps):
    """The joint's position after each step on n substeps, sampling the move shift s early."""
    x = v = 0.0
    out = []
    for i in range(steps):
        xt, vt = move(i * H + H - shift, duration, amplitude)
        dt = H / n
        dd = dt * dt * K + dt * D
        for _ in range(n):
            v = (v + dt * K * (xt - x) + dd * vt) / (1 + dd)
            x = x + dt * v
        out.append(x)
    return np.array(out)


def main():
    print("move (s, rad) | substeps | best shift (h) | formula (h) | apart: best, formula, none (mrad)")
    for duration, amplitude in ((1.0, 1.0), (0.35, 0.6)):
        steps = int(duration * 240) + 60
        ref = follow(4, 0.0, duration, amplitude, steps)
        for n in (1, 2, 3):
            apart = lambda s: np.abs(follow(n, s * H, duration, amplitude, steps) - ref).max()
            grid = np.linspace(-0.1, 0.6, 141)
            errs = [apart(g) for g in grid]
            best = grid[int(np.argmin(errs))]
            formula = 0.5 * (1 / n - 1 / 4)
            print(
                f"{duration} s, {amplitude} rad | {n} | {best:.3f} | {formula:.3f} | "
                f"{1e3 * min(errs):.3f}, {1e3 * apart(formula):.3f}, {1e3 * apart(0.0):.3f}"
            )


if __name__ == "__main__":
    main()
