"""An independent check of tuned gains on a URDF arm: Pinocchio's ABA in SciPy, the law by hand.

Run ``python benchmarks/check_urdf_gains.py OUT_DIR [--controller NAME] [--tip-link LINK]
[--urdf FILE] [--horizon 20] [--method LSODA] [--json FILE]`` where ``OUT_DIR`` holds the
``gains.toml`` (and ``report.json``) of ``python -m controlarm.tune --urdf FILE --out OUT_DIR``.

Nothing of controlarm is imported: the file is read with ``tomllib``, the arm is
Pinocchio's, the law and the checks are typed here in NumPy from what controlarm's
sources say (read, not called). Exit status 0 when every checked requirement holds
for every controller in the file, 1 otherwise, 2 on bad arguments or a file that
this check cannot rebuild (a sampled controller, a fuzzy PD, a trajectory or a
disturbance scenario are refused, not guessed).

What is implemented, and where its structure comes from
-------------------------------------------------------
*Arm*: ``pinocchio.buildModelFromUrdf`` of the recorded URDF (its sha256 must be
the record's ``file_sha256``), reduced by ``pinocchio.buildReducedModel`` to the
joints that support the tip link (``tip_link`` of the record, or ``--tip-link``,
which must agree): every other joint (a gripper's fingers) locked at 0 clipped into
its limits, as ``controlarm/arm/_urdf.py`` locks side branches. The joints left,
in order, must be the record's ``joints`` (``urdf_arm(...).joint_names``).
Dynamics ``qdd = ABA(q, qd, tau - b qd)``, ``b`` the URDF's ``<dynamics damping>``
(controlarm's viscous ``b``; Pinocchio's ABA ignores ``model.damping``, checked at
start); the URDF's ``friction`` attribute is not modelled (controlarm's
``urdf_arm`` leaves Coulomb friction out unless told ``coulomb="urdf"``, and
``load_controller`` does not tell it). Gravity ``(0, 0, -9.81)``, as both default.

*Rotors* (``--rotor-inertia J_m,... [--gear-ratio N,...]``, per joint in the
record's order): the reflected inertia ``N^2 J_m`` added by hand to the diagonal
of CRBA's ``M`` (``docs/arm_real.rst``, "Motors and gears"), ``qdd`` solved
from ``M qdd = tau - b qd - nle`` instead of ABA. A URDF arm's record names the
file, not the rotors of ``urdf_arm(..., rotor_inertia=, gear_ratio=)`` it was
tuned with: they are given here, or the check runs on the arm without them.

*Another plant* (``--plant-urdf FILE [--plant-coulomb urdf|c,... --coulomb-velocity v]
[--feedforward-model model.toml]``): gains tuned on one arm checked on another (an
identified model's gains on the "true" arm, ``benchmarks/identify_arm6_to_tune.py``).
The plant is ``FILE``'s chain (its inertials and damping; the same joints), with
Coulomb friction ``c tanh(qd / v)`` (``v`` 1e-4 rad/s: a stuck joint creeps instead
of sticking) from ``FILE``'s ``<dynamics friction>`` or the values given; the law,
its feed-forward and the limits stay the record's. ``pd_gc``'s ``G(q)`` is the
record's URDF's, or, with ``--feedforward-model``, that chain with each joint's body
replaced by the file's ``[arm.links.<child link>]`` (``mass``, ``com`` in the link
frame, ``inertia`` about the com, read with ``tomllib``): what ``tune --model``
compensated. controlarm's ``report.json`` is then of the other arm: its differences
are printed, not expected to vanish.

*Laws* (``controlarm/controllers/_pid.py``, the kinds' structure in
``controlarm/tune/_kinds.py`` and the command line's ``STRUCTURES`` in
``controlarm/tune/_cli.py``), per joint, ``e = q_ref - q``:

* ``pd``: ``u = kp e - kd qd`` (derivative on the measurement);
* ``pd_gc``: the same plus ``G(q)`` (``pinocchio.computeGeneralizedGravity`` of
  the same arm) before the limit;
* ``pid``: ``u = kp e - kd qd + ki xi``, conditional anti-windup
  ``xi' = 0`` while ``|u| > tau_max`` and ``e u > 0``, else ``xi' = e``;
* ``pid_quintic``: the PID with the derivative on the error,
  ``kd (e - xf) / Tf``, ``xf' = (e - xf) / Tf`` (``Tf = filter_time``), fed the
  quintic ``q0 + (qf - q0)(10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / reference_time``
  clipped to [0, 1];
* every law: ``tau = clip(u, -tau_max, tau_max)``; the controller's states
  (``xi`` then ``xf``) start at 0 and the arm at rest at the scenario's
  ``initial`` (as ``controlarm/tune/_verify.py``'s ``_initial_state``).

The options are read from the record's keys (``derivative``, ``anti_windup``,
``gravity_compensation``, ``reference``), so a record's name is only a label.

*Run*: ``scipy.integrate.solve_ivp`` (LSODA by default, ``rtol`` 1e-8, ``atol``
1e-10), from 0 to ``--horizon`` (20 s), the step at t = 0, restarted at the end of
a quintic move; output every 1 ms (controlarm's verification grid).

*Checks*, per scenario and joint, on the progress ``p = (q - initial) / amplitude``
(``controlarm/metrics/_step.py``): overshoot ``100 max(0, max p - 1)`` and
undershoot ``100 max(0, -min p)`` within the file's limits (+1e-7 %); ``|p - 1|``
within ``settling_band`` at the end and over the last 20 % of the run; at rest at
the end (``|qd| < 1e-3`` rad/s, for the loop's equilibrium requirement); the applied
``|tau| <= tau_max``; with ``steady_state_error`` the end error within it (%); with
``joint_limits`` (a margin) the angle within the URDF's range less the margin, and
with ``joint_velocity`` (a fraction) ``|qd|`` within that share of the URDF's
velocity limit (both reported, and counted only when the file requires them). The
result is compared with ``report.json``'s ``verified`` step metrics.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import sys
import time
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin  # type: ignore[import-untyped]  # no stubs
from scipy.integrate import solve_ivp

RTOL, ATOL, DT = 1e-8, 1e-10, 1e-3
PERCENT_TOL = 1e-7
TAIL = 0.2  # the last fifth of the run stays in the band
REST_SPEED = 1e-3  # rad/s: at rest at the end of the run
KEYS = {
    "format", "kind", "kp", "ki", "kd", "reference", "reference_time", "derivative",
    "filter_time", "gravity_compensation", "anti_windup", "tau_max", "arm",
    "requirements", "scenarios",
}  # fmt: skip
CHECKED = {
    "overshoot", "undershoot", "settling_band", "tau_max", "steady_state_error",
    "joint_limits", "joint_lower", "joint_upper", "joint_velocity", "joint_velocity_limit",
}  # fmt: skip


class CheckError(ValueError):
    """A file or an argument this check cannot use (exit status 2)."""


@dataclass(frozen=True)
class Law:
    """One controller of ``gains.toml`` as typed here (arrays per joint)."""

    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray | None
    tau_max: np.ndarray
    on_error: bool
    filter_time: np.ndarray
    conditional: bool
    gravity: bool
    quintic: bool
    reference_time: float

    @property
    def nz(self) -> int:
        n = self.kp.size
        return n * ((self.ki is not None) + self.on_error)


def _vec(rec: dict[str, Any], key: str, n: int) -> np.ndarray:
    v = np.atleast_1d(np.asarray(rec[key], float))
    if v.size not in (1, n):
        raise CheckError(f"{key} must have 1 or {n} entries, got {v.size}")
    return np.broadcast_to(v, (n,)).copy()


def read_law(name: str, rec: dict[str, Any]) -> Law:
    """The law of record ``name`` (``CheckError`` for what is not modelled here)."""
    unknown = sorted(set(rec) - KEYS)
    if unknown:
        raise CheckError(f"[{name}]: options not modelled here: {unknown}")
    kind = rec.get("kind")
    if kind not in ("pd", "pid"):
        raise CheckError(f"[{name}]: kind must be 'pd' or 'pid' here, got {kind!r}")
    if rec.get("reference", "step") not in ("step", "quintic"):
        raise CheckError(f"[{name}]: reference must be step or quintic, got {rec['reference']!r}")
    if rec.get("derivative", "measurement") not in ("measurement", "error"):
        raise CheckError(f"[{name}]: unknown derivative {rec['derivative']!r}")
    aw = rec.get("anti_windup", "conditional") if kind == "pid" else "none"
    if aw not in ("conditional", "none"):
        raise CheckError(f"[{name}]: anti_windup must be conditional or none, got {aw!r}")
    n = len(rec["kp"])
    return Law(
        kp=_vec(rec, "kp", n),
        kd=_vec(rec, "kd", n),
        ki=_vec(rec, "ki", n) if kind == "pid" else None,
        tau_max=_vec(rec, "tau_max", n),
        on_error=rec.get("derivative", "measurement") == "error",
        filter_time=_vec(rec, "filter_time", n) if "filter_time" in rec else np.full(n, 0.01),
        conditional=aw == "conditional",
        gravity=bool(rec.get("gravity_compensation", False)),
        quintic=rec.get("reference", "step") == "quintic",
        reference_time=float(rec.get("reference_time", 1.0)),
    )


# ---------------------------------------------------------------------------
# The arm: Pinocchio, cut at the tip link
# ---------------------------------------------------------------------------


def urdf_limits(path: Path, joints: list[str]) -> dict[str, np.ndarray]:
    """``lower``, ``upper``, ``velocity``, ``damping`` of ``joints`` from the URDF's XML
    (``-inf``/``inf`` for a continuous joint or a missing attribute, damping 0)."""
    root = ET.parse(path).getroot()
    found = {j.get("name"): j for j in root.iter("joint")}
    out: dict[str, list[float]] = {k: [] for k in ("lower", "upper", "velocity", "damping")}
    for name in joints:
        j = found[name]
        lim, dyn = j.find("limit"), j.find("dynamics")
        cont = j.get("type") == "continuous"

        def attr(el: Any, key: str, default: float) -> float:
            return float(el.get(key)) if el is not None and el.get(key) is not None else default

        out["lower"].append(-np.inf if cont else attr(lim, "lower", -np.inf))
        out["upper"].append(np.inf if cont else attr(lim, "upper", np.inf))
        out["velocity"].append(attr(lim, "velocity", np.inf))
        out["damping"].append(attr(dyn, "damping", 0.0))
    return {k: np.array(v) for k, v in out.items()}


class PinArm:
    """The arm of a record: Pinocchio's model of the URDF reduced to the tip link's chain."""

    def __init__(
        self, path: Path, tip_link: str, joints: list[str], rotor: np.ndarray | None = None
    ) -> None:
        full = pin.buildModelFromUrdf(str(path))
        if not full.existFrame(tip_link):
            raise CheckError(f"tip_link {tip_link!r} is not a frame of {str(path)!r}")
        keep = set(full.supports[full.frames[full.getFrameId(tip_link)].parentJoint])
        lock = [j for j in range(1, full.njoints) if j not in keep]
        q_lock = pin.neutral(full)
        for j in lock:  # locked at zero, clipped into the joint's range
            jm = full.joints[j]
            if jm.nq == 1:
                lo = full.lowerPositionLimit[jm.idx_q]
                hi = full.upperPositionLimit[jm.idx_q]
                q_lock[jm.idx_q] = min(max(0.0, lo), hi)
        self.model = pin.buildReducedModel(full, lock, q_lock) if lock else full
        self.data = self.model.createData()
        names = list(self.model.names)[1:]
        if names != list(joints):
            raise CheckError(
                f"the chain to {tip_link!r} has the joints {names}, the record {list(joints)}"
            )
        self.n = len(names)
        jm = [self.model.joints[self.model.getJointId(nm)] for nm in names]
        self.iv = np.array([j.idx_v for j in jm])
        self.iq = np.array([j.idx_q for j in jm])
        self.nq2 = np.array([j.nq == 2 for j in jm])  # continuous: (cos, sin)
        self.limits = urdf_limits(path, names)
        self.b = self.limits["damping"]
        if rotor is not None and np.shape(rotor) != (self.n,):
            raise CheckError(f"the reflected inertia needs {self.n} values, got {np.shape(rotor)}")
        self.rotor = rotor  # N^2 J_m per joint, added to M's diagonal here (None: no rotors)
        self.coulomb, self.coulomb_velocity = np.zeros(self.n), 1e-4  # --plant-coulomb
        self.feedforward = (self.model, self.data)  # G(q) of the law (--feedforward-model)
        self._check_aba_ignores_damping()

    def config(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration vector of the joint angles ``q`` (n,)."""
        c = np.zeros(self.model.nq)
        one = ~self.nq2
        c[self.iq[one]] = q[one]
        c[self.iq[self.nq2]] = np.cos(q[self.nq2])
        c[self.iq[self.nq2] + 1] = np.sin(q[self.nq2])
        return c

    def qdd(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``M^-1 (tau - b qd - C qd - G)`` by ABA, in the record's joint order; with rotors,
        ``(M + diag(N^2 J_m))^-1 (...)`` from CRBA's ``M`` and the nonlinear effects (the
        rotors' inertia added by hand, not through Pinocchio's ``armature``)."""
        v = np.zeros(self.model.nv)
        t = np.zeros(self.model.nv)
        dry = self.coulomb * np.tanh(qd / self.coulomb_velocity)  # zeros without Coulomb
        v[self.iv], t[self.iv] = qd, tau - self.b * qd - dry
        c = self.config(q)
        if self.rotor is None:
            return np.asarray(pin.aba(self.model, self.data, c, v, t))[self.iv]
        M = pin.crba(self.model, self.data, c)
        M = np.triu(M) + np.triu(M, 1).T
        M[self.iv, self.iv] += self.rotor
        nle = pin.nonLinearEffects(self.model, self.data, c, v)
        return np.linalg.solve(M, t - nle)[self.iv]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``G(q)``, N m."""
        g = pin.computeGeneralizedGravity(*self.feedforward, self.config(q))
        return np.asarray(g)[self.iv]

    def _check_aba_ignores_damping(self) -> None:
        """The damping is applied here once: ABA must equal ``M^-1 (tau - nle)``."""
        rng = np.random.default_rng(0)
        q, qd, tau = rng.uniform(-1, 1, (3, self.n))
        c, v = self.config(q), np.zeros(self.model.nv)
        v[self.iv] = qd
        t = np.zeros(self.model.nv)
        t[self.iv] = tau
        M = pin.crba(self.model, self.data, c)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(self.model, self.data, c, v)
        a = pin.aba(self.model, self.data, c, v, t)
        if not np.allclose(a, np.linalg.solve(M, t - nle), rtol=1e-9, atol=1e-9):
            raise CheckError("Pinocchio's ABA applies model.damping or armature: not modelled")


def with_plant(
    arm: PinArm, path: str, coulomb: str | None, velocity: float, tip: str, joints: list[str]
) -> PinArm:
    """The arm simulated: the URDF ``path`` (its inertials, its ``<dynamics damping>``) with
    Coulomb friction ``c tanh(qd / velocity)`` (``coulomb``: ``urdf`` for its ``<dynamics
    friction>``, or values), the feed-forward and the limits those of the record's ``arm``."""
    try:
        plant = PinArm(Path(path), tip, joints, arm.rotor)
    except (OSError, ValueError) as exc:
        raise CheckError(f"--plant-urdf {path!r}: {exc}") from None
    if coulomb == "urdf":
        root = ET.parse(path).getroot()
        dyn = {j.get("name"): j.find("dynamics") for j in root.iter("joint")}
        plant.coulomb = np.array(
            [float(d.get("friction", 0)) if (d := dyn[j]) is not None else 0.0 for j in joints]
        )
    elif coulomb is not None:
        plant.coulomb = _floats(coulomb, "--plant-coulomb")  # type: ignore[assignment]
        if plant.coulomb.shape != (plant.n,) or np.any(plant.coulomb < 0):
            raise CheckError(f"--plant-coulomb needs {plant.n} values >= 0, got {coulomb!r}")
    if not velocity > 0:
        raise CheckError(f"--coulomb-velocity must be positive, got {velocity!r}")
    plant.coulomb_velocity = velocity
    plant.feedforward, plant.limits = arm.feedforward, arm.limits
    return plant


def feedforward_model(arm: PinArm, path: str, urdf: Path) -> None:
    """Set the law's ``G(q)`` to that of a controlarm model file (``[arm.links.<link>]``:
    ``mass``, ``com`` in the link frame, ``inertia`` ixx ixy ixz iyy iyz izz about the
    com), read with ``tomllib``: the record's chain with each joint's body replaced."""
    try:
        doc = tomllib.loads(Path(path).read_text())
        links = doc["arm"]["links"]
    except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError) as exc:
        raise CheckError(f"--feedforward-model {path!r}: not a URDF model file ({exc})") from None
    child = {j.get("name"): j.find("child") for j in ET.parse(urdf).getroot().iter("joint")}
    model = pin.Model(arm.model)
    for name in list(model.names)[1:]:
        link = child[name].get("link")  # type: ignore[union-attr]
        if link not in links:
            raise CheckError(f"--feedforward-model {path!r}: no link {link!r}")
        v = links[link]
        i = np.asarray(v["inertia"], float)[[0, 1, 2, 1, 3, 4, 2, 4, 5]].reshape(3, 3)
        com = np.asarray(v["com"], float)
        model.inertias[model.getJointId(name)] = pin.Inertia(float(v["mass"]), com, i)
    arm.feedforward = (model, model.createData())


def load_arm(
    rec: dict[str, Any], urdf: str | None, tip_link: str | None, rotor: np.ndarray | None = None
) -> PinArm:
    """The arm of ``rec['arm']``: its URDF (or ``urdf``) checked against its sha256; ``rotor``
    the reflected inertia ``N^2 J_m`` per joint to add (None: none)."""
    arm = rec.get("arm", {})
    if arm.get("type") != "urdf":
        raise CheckError(f"the arm must be a URDF arm, got type {arm.get('type')!r}")
    tip = arm.get("tip_link")
    if tip_link is not None and tip_link != tip:
        raise CheckError(f"--tip-link {tip_link!r} is not the record's tip_link {tip!r}")
    path = Path(urdf or arm.get("path", ""))
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise CheckError(f"the URDF {str(path)!r} cannot be read: {exc.strerror}") from None
    if digest != arm.get("file_sha256"):
        raise CheckError(f"the URDF {str(path)!r} is not the one tuned on (sha256 differs)")
    return PinArm(path, tip, arm["joints"], rotor)


# ---------------------------------------------------------------------------
# The run
# ---------------------------------------------------------------------------


def reference(law: Law, q0: np.ndarray, qf: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """``q_ref`` at ``t`` (scalar: (n,); array: (n, K))."""
    T = np.asarray(t, float)
    if not law.quintic:
        return qf if T.ndim == 0 else np.repeat(qf[:, None], T.size, axis=1)
    s = np.clip(T / law.reference_time, 0.0, 1.0)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    return q0 + (qf - q0) * shape if T.ndim == 0 else q0[:, None] + np.outer(qf - q0, shape)


def command(
    law: Law, q_ref: np.ndarray, q: np.ndarray, qd: np.ndarray, z: np.ndarray, g: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(tau, u, zdot)`` of the law (arrays (n,) or (n, K) alike); ``g``: ``G(q)`` or 0."""
    n = law.kp.size
    col = (lambda a: a) if q.ndim == 1 else (lambda a: a[:, None])
    e = q_ref - q
    u = col(law.kp) * e + g
    k = n if law.ki is not None else 0
    zdot = []
    if law.on_error:
        xf = z[k : k + n]
        u = u + col(law.kd) * (e - xf) / col(law.filter_time)
        xf_dot = (e - xf) / col(law.filter_time)
    else:
        u = u - col(law.kd) * qd
    lim = col(law.tau_max)
    if law.ki is not None:
        u = u + col(law.ki) * z[:n]
        hold = (np.abs(u) > lim) & (e * u > 0) if law.conditional else np.zeros(e.shape, bool)
        zdot.append(np.where(hold, 0.0, e))
    if law.on_error:
        zdot.append(xf_dot)
    tau = np.clip(u, -lim, lim)
    return tau, u, np.concatenate(zdot) if zdot else np.zeros((0, *e.shape[1:]))


def simulate(
    law: Law, arm: PinArm, q0: np.ndarray, qf: np.ndarray, horizon: float, method: str
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """The closed loop from rest at ``q0``: times (K,), states (2n + nz, K), solver facts."""
    n = arm.n

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        q, qd, z = x[:n], x[n : 2 * n], x[2 * n :]
        g = arm.gravity(q) if law.gravity else 0.0
        tau, _, zdot = command(law, reference(law, q0, qf, t), q, qd, z, g)
        return np.concatenate([qd, arm.qdd(q, qd, tau), zdot])

    T = np.linspace(0.0, horizon, round(horizon / DT) + 1)
    cuts = [0.0, horizon]
    if law.quintic and 0 < law.reference_time < horizon:
        cuts.insert(1, law.reference_time)
    x = np.concatenate([q0, np.zeros(n + law.nz)])
    parts: list[np.ndarray] = []
    nfev, start = 0, time.perf_counter()
    for a, b in itertools.pairwise(cuts):
        te = T[(a - 1e-12 <= T) & (b + 1e-12 >= T)]
        sol = solve_ivp(rhs, (a, b), x, method=method, t_eval=te, rtol=RTOL, atol=ATOL)
        if not sol.success:
            raise RuntimeError(
                f"solve_ivp ({method}) failed at t = {sol.t[-1]:.4g}: {sol.message}"
            )
        nfev += sol.nfev
        parts.append(sol.y if not parts else sol.y[:, 1:])  # the cut's sample once
        x = sol.y[:, -1]
    facts = {"method": method, "nfev": nfev, "seconds": time.perf_counter() - start}
    return T, np.concatenate(parts, axis=1), facts


# ---------------------------------------------------------------------------
# The checks
# ---------------------------------------------------------------------------


def settling_time(T: np.ndarray, p: np.ndarray, band: float) -> float:
    """When ``|p - 1|`` enters ``band`` for good, interpolated at the band's edge."""
    out = np.abs(p - 1.0) > band
    if not out.any():
        return 0.0
    k = int(np.flatnonzero(out)[-1])
    if k == p.size - 1:
        return float("inf")
    edge = 1.0 + band if p[k] > 1.0 else 1.0 - band
    return float(T[k] + (edge - p[k]) / (p[k + 1] - p[k]) * (T[k + 1] - T[k]))


def rise_time(T: np.ndarray, p: np.ndarray) -> float:
    """From 10 % to 90 % of the step, crossings interpolated."""

    def first(level: float) -> float:
        k = np.flatnonzero(p >= level)
        if k.size == 0:
            return float("inf")
        i = int(k[0])
        if i == 0:
            return float(T[0])
        return float(T[i - 1] + (level - p[i - 1]) / (p[i] - p[i - 1]) * (T[i] - T[i - 1]))

    return first(0.9) - first(0.1)


def _per_joint(value: Any, n: int, default: float | None = None) -> np.ndarray | None:
    """A requirement as one value per joint (a bool True as ``default``), None when off."""
    if value is None or value is False:
        return None
    if value is True:
        value = default
    return np.broadcast_to(np.asarray(value, float), (n,)).copy()


def joint_rows(
    law: Law, arm: PinArm, req: dict[str, Any], sc: dict[str, Any], T: np.ndarray, X: np.ndarray
) -> list[dict[str, Any]]:
    """The measured values and limits of each joint on one scenario's run."""
    n = arm.n
    q0, amp = np.asarray(sc["initial"], float), np.asarray(sc["amplitude"], float)
    q, qd, z = X[:n], X[n : 2 * n], X[2 * n :]
    g = np.stack([arm.gravity(q[:, k]) for k in range(T.size)], 1) if law.gravity else 0.0
    tau, u, _ = command(law, reference(law, q0, q0 + amp, T), q, qd, z, g)
    p = (q - q0[:, None]) / amp[:, None]
    band = float(req.get("settling_band", 0.02))
    tail = (1.0 - TAIL) * T[-1] <= T
    lower = _per_joint(req.get("joint_lower"), n)
    upper = _per_joint(req.get("joint_upper"), n)
    lower = arm.limits["lower"] if lower is None else lower
    upper = arm.limits["upper"] if upper is None else upper
    vlim = _per_joint(req.get("joint_velocity_limit"), n)
    vlim = arm.limits["velocity"] if vlim is None else vlim
    rows = []
    for i in range(n):
        rows.append(
            {
                "joint": i,
                "overshoot": 100 * max(0.0, float(p[i].max()) - 1.0),
                "undershoot": 100 * max(0.0, -float(p[i].min())),
                "end_error": 100 * abs(1.0 - float(p[i, -1])),
                "tail_error": 100 * float(np.abs(p[i, tail] - 1.0).max()),
                "settling_time": settling_time(T, p[i], band),
                "rise_time": rise_time(T, p[i]),
                "final_value": float(q[i, -1]),
                "end_speed": abs(float(qd[i, -1])),
                "peak_torque": float(np.abs(tau[i]).max()),
                "peak_command": float(np.abs(u[i]).max()),
                "clearance": float(min(q[i].min() - lower[i], upper[i] - q[i].max())),
                "peak_speed": float(np.abs(qd[i]).max()),
                "speed_limit": float(vlim[i]),
                "band": 100 * band,
            }
        )
    return rows


def verdicts(row: dict[str, Any], law: Law, req: dict[str, Any], n: int) -> list[str]:
    """The requirements that row ``row`` fails (empty: every checked one holds)."""
    i, bad = row["joint"], []

    def limit(key: str, default: Any = None, on: float | None = None) -> float | None:
        v = _per_joint(req.get(key, default), n, on)
        return None if v is None else float(v[i])

    for key in ("overshoot", "undershoot"):
        lim = limit(key, 2.0)
        if lim is not None and row[key] > lim + PERCENT_TOL:
            bad.append(f"{key} {row[key]:.4g} % > {lim:g} %")
    if row["end_error"] > row["band"] + PERCENT_TOL:
        bad.append(f"outside the band at the end ({row['end_error']:.3g} %)")
    if row["tail_error"] > row["band"] + PERCENT_TOL:
        bad.append(f"outside the band in the last {100 * TAIL:g} % ({row['tail_error']:.3g} %)")
    if row["end_speed"] > REST_SPEED:
        bad.append(f"not at rest at the end (|qd| {row['end_speed']:.3g} rad/s)")
    if row["peak_torque"] > law.tau_max[i] * (1 + 1e-12):
        bad.append(f"|tau| {row['peak_torque']:.4g} > {law.tau_max[i]:g} N m")
    sse = limit("steady_state_error")
    if sse is not None and row["end_error"] > sse + PERCENT_TOL:
        bad.append(f"steady-state error {row['end_error']:.3g} % > {sse:g} %")
    margin = limit("joint_limits", on=0.0)
    if margin is not None and row["clearance"] < margin:
        bad.append(f"joint limit clearance {row['clearance']:.4g} rad < {margin:g}")
    frac = limit("joint_velocity", on=1.0)
    if frac is not None and row["peak_speed"] > frac * row["speed_limit"] * (1 + 1e-9):
        bad.append(f"|qd| {row['peak_speed']:.4g} > {frac:g} x {row['speed_limit']:g} rad/s")
    return bad


# ---------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------


def print_table(name: str, joints: list[str], rows: list[dict[str, Any]], req: dict) -> None:
    """The per-joint table of one controller and scenario."""

    def on(key: str) -> str:
        return "off" if req.get(key) is None or req.get(key) is False else "on"

    lim, vel = on("joint_limits"), on("joint_velocity")
    print(
        f"{'joint':<22}{'os %':>7}{'us %':>7}{'end %':>8}{'tail %':>8}{'ts s':>8}"
        f"{'|tau|max':>10}{'|u|max':>10}{'clear rad':>11}{'|qd|max':>9}{'limit':>7}"
    )
    for r in rows:
        print(
            f"{joints[r['joint']]:<22}{r['overshoot']:7.3f}{r['undershoot']:7.3f}"
            f"{r['end_error']:8.3f}{r['tail_error']:8.3f}{r['settling_time']:8.4f}"
            f"{r['peak_torque']:10.4g}{r['peak_command']:10.4g}{r['clearance']:11.4g}"
            f"{r['peak_speed']:9.4g}{r['speed_limit']:7.4g}"
        )
    print(f"  (joint limits required: {lim}; velocity limits required: {vel})")


def _difference(theirs: Any, ours: float) -> float:
    """``theirs - ours``; 0 where both are the same infinity, nan where theirs is absent."""
    if theirs is None:
        return float("nan")
    return 0.0 if float(theirs) == ours else float(theirs) - ours


def compare(rows: list[dict[str, Any]], theirs: list[dict[str, Any]] | None) -> float:
    """Print controlarm's verified metrics beside these; return the largest difference
    in overshoot or undershoot, percentage points (nan without a report)."""
    if not theirs:
        print("  no report.json metrics to compare")
        return float("nan")
    keys = ("settling_time", "rise_time", "overshoot", "undershoot", "final_value", "peak_torque")
    print("  controlarm's report.json minus this check (its final value at the end of its run):")
    print("  " + f"{'joint':<8}" + "".join(f"{k:>15}" for k in keys))
    worst = 0.0
    for r, m in zip(rows, theirs, strict=True):
        diffs = [_difference(m.get(k), r[k]) for k in keys]
        worst = max(worst, abs(diffs[2]), abs(diffs[3]))
        print("  " + f"{m.get('label', r['joint']):<8}" + "".join(f"{d:15.3e}" for d in diffs))
    return worst


def _floats(text: str | None, what: str) -> np.ndarray | None:
    if text is None:
        return None
    try:
        return np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise CheckError(f"{what} must be comma-separated numbers, got {text!r}") from None


def reflected_inertia(args: argparse.Namespace) -> np.ndarray | None:
    """``N^2 J_m`` per joint from ``--rotor-inertia`` and ``--gear-ratio`` (None: no rotors)."""
    jm = _floats(args.rotor_inertia, "--rotor-inertia")
    ratio = _floats(args.gear_ratio, "--gear-ratio")
    if jm is None:
        if ratio is not None:
            raise CheckError("--gear-ratio needs --rotor-inertia (a gear alone adds nothing)")
        return None
    if ratio is not None and ratio.size not in (1, jm.size):
        raise CheckError(f"--gear-ratio needs 1 or {jm.size} values, got {ratio.size}")
    if np.any(jm < 0):
        raise CheckError(f"--rotor-inertia must be >= 0, got {args.rotor_inertia!r}")
    return (1.0 if ratio is None else ratio) ** 2 * jm


def check_controller(
    name: str, rec: dict[str, Any], report: dict[str, Any], args: argparse.Namespace
) -> dict[str, Any]:
    """Simulate and check one controller on every scenario; print and return the outcome."""
    law = read_law(name, rec)
    arm = load_arm(rec, args.urdf, args.tip_link, reflected_inertia(args))
    if args.feedforward_model is not None:
        feedforward_model(arm, args.feedforward_model, Path(args.urdf or rec["arm"]["path"]))
    if args.plant_urdf is not None:
        tip, joints = rec["arm"].get("tip_link"), rec["arm"]["joints"]
        arm = with_plant(
            arm, args.plant_urdf, args.plant_coulomb, args.coulomb_velocity, tip, joints
        )
    elif args.plant_coulomb is not None:
        raise CheckError("--plant-coulomb needs --plant-urdf")
    req = dict(rec.get("requirements", {}))
    skipped = sorted(set(req) - CHECKED - {"margin_poses", "margin_check_poses"})
    out: dict[str, Any] = {"controller": name, "scenarios": [], "skipped": skipped}
    verified = report.get(name, {}).get("verified") or []
    for k, sc in enumerate(rec.get("scenarios", [])):
        if any(key.startswith("trajectory") or key == "disturbance" for key in sc):
            raise CheckError(f"[{name}] scenario {sc.get('name')!r}: not a plain step")
        q0 = np.asarray(sc["initial"], float)
        qf = q0 + np.asarray(sc["amplitude"], float)
        T, X, facts = simulate(law, arm, q0, qf, args.horizon, args.method)
        rows = joint_rows(law, arm, req, sc, T, X)
        fails = {arm.model.names[1 + r["joint"]]: verdicts(r, law, req, arm.n) for r in rows}
        print(f"\n[{name}] scenario {sc.get('name', k)!r}: {args.horizon:g} s, {facts['method']}, "
              f"{facts['nfev']} evaluations, {facts['seconds']:.1f} s")  # fmt: skip
        print_table(name, list(arm.model.names)[1:], rows, req)
        worst = compare(rows, verified[k] if k < len(verified) else None)
        holds = not any(fails.values())
        for joint, why in fails.items():
            for w in why:
                print(f"  FAIL {joint}: {w}")
        print(f"  {'PASS' if holds else 'FAIL'} [{name}] {sc.get('name', k)!r}")
        out["scenarios"].append(
            {"name": sc.get("name"), "holds": holds, "fails": fails, "rows": rows,
             "max_percent_difference": worst, **facts}
        )  # fmt: skip
    if skipped:
        print(f"  not checked here: {skipped}")
    out["holds"] = all(s["holds"] for s in out["scenarios"])
    return out


def main(argv: list[str] | None = None) -> int:
    """The command line; see the module's docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", help="the directory of gains.toml (and report.json)")
    ap.add_argument("--controller", action="append", help="a table of gains.toml (default all)")
    ap.add_argument("--tip-link", help="the chain's tip link (must be the record's)")
    ap.add_argument("--urdf", help="the URDF, where not at the recorded path")
    ap.add_argument("--horizon", type=float, default=20.0, help="run length, s (default 20)")
    ap.add_argument("--method", default="LSODA", choices=("LSODA", "Radau", "BDF"))
    ap.add_argument("--json", help="write the outcome here")
    ap.add_argument(
        "--rotor-inertia",
        help="the rotors' J_m per joint, kg m^2, comma-separated (the record does not say: "
        "give what the arm was tuned or is to be checked with); default none",
    )
    ap.add_argument("--gear-ratio", help="N per joint, comma-separated (default 1)")
    ap.add_argument(
        "--plant-urdf",
        help="simulate this URDF's arm (inertials, damping) instead of the record's, the law "
        "and the limits unchanged: gains checked on another arm than the one tuned on",
    )
    ap.add_argument(
        "--plant-coulomb",
        help="Coulomb friction of the plant, c tanh(qd / v): 'urdf' (its <dynamics friction>) "
        "or N m per joint, comma-separated (default none)",
    )
    ap.add_argument("--coulomb-velocity", type=float, default=1e-4, help="v, rad/s (1e-4)")
    ap.add_argument(
        "--feedforward-model",
        help="pd_gc's G(q) from this controlarm model file's links (what --model tuned on) "
        "instead of the record's URDF",
    )
    args = ap.parse_args(argv)
    out = Path(args.out_dir)
    try:
        gains = tomllib.loads((out / "gains.toml").read_text())
        rp = out / "report.json"
        report = json.loads(rp.read_text()) if rp.exists() else {}
        names = args.controller or list(gains)
        missing = [k for k in names if k not in gains]
        if missing:
            raise CheckError(f"--controller {missing} not in gains.toml (it has {list(gains)})")
        if not args.horizon > 0:
            raise CheckError(f"--horizon must be positive, got {args.horizon!r}")
        results = [check_controller(k, gains[k], report, args) for k in names]
    except (CheckError, OSError, tomllib.TOMLDecodeError, KeyError) as exc:
        print(f"check_urdf_gains: {exc}", file=sys.stderr)
        return 2
    holds = all(r["holds"] for r in results)
    print(f"\n{'PASS' if holds else 'FAIL'}: " + ", ".join(
        f"{r['controller']} {'holds' if r['holds'] else 'fails'}" for r in results))  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    return 0 if holds else 1


if __name__ == "__main__":
    sys.exit(main())
