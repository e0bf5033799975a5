"""Logs of known arms for the identification tests: multi-sine trajectories, exact torques."""

import numpy as np


def multisine(n, *, duration=6.0, rate=250.0, harmonics=4, base=0.25, amplitude=0.5, seed=0):
    """``t, q, qd, qdd`` of a sum of sines per joint (harmonics of ``base`` Hz), exact."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate)
    w = 2 * np.pi * base * np.arange(1, harmonics + 1)
    a = rng.uniform(-1, 1, (n, harmonics)) * amplitude / np.arange(1, harmonics + 1)
    phase = rng.uniform(0, 2 * np.pi, (n, harmonics))
    arg = t[:, None, None] * w[None, None, :] + phase[None]
    q = np.sum(a * np.sin(arg), axis=2)
    qd = np.sum(a * w * np.cos(arg), axis=2)
    qdd = np.sum(-a * w**2 * np.sin(arg), axis=2)
    return t, q, qd, qdd


def torques(arm, q, qd, qdd, offset=0.0):
    """The arm's inverse dynamics with its exact (``sign``) dry friction, plus an offset."""
    smooth = arm.inverse_dynamics(q, qd, qdd)
    return smooth - arm.friction_torque(qd) + arm.friction_torque(qd, form="exact") + offset


def log(arm, *, offset=0.0, **kwargs):
    """A noise-free log with exact ``qd`` and ``qdd``."""
    t, q, qd, qdd = multisine(arm.n_links, **kwargs)
    return {"t": t, "q": q, "qd": qd, "qdd": qdd, "tau": torques(arm, q, qd, qdd, offset)}
