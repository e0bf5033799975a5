"""Tuned controllers written whole, and read back: :func:`load_controller`.

A record holds everything a tuned controller was verified as: its kind, its
gains, every structure option under the factory's keyword names, the torque
limit and the sample time, the reference it was fed, the arm it was tuned
for (with a sha256 that a file from another arm fails), the requirements and
the scenarios (a trajectory's values, a disturbance's torques). ``gains.toml``
holds one table per controller, ``report.json`` the same record under
``"controller"``.

A loaded controller runs each scenario as the tuner's verification did
(:meth:`LoadedController.response`): from rest at the scenario's initial angles
fed its reference, or, for a disturbance scenario, from the held equilibrium
under the constant reference at its initial angles with the torques ``d[i]``
from t = 0 (:func:`~._scenario_runs.scenario_start`, of :mod:`._disturbance`'s
functions).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._closed_loop import ClosedLoop, closed_loop
from .._typing import ArmLike
from .._validation import did_you_mean
from ..arm import ArmParams, as_arm, planar_arm, urdf_arm
from ..controllers import ControllerIOSystem, DiscreteController, Reference
from ..simulation import SampledLoop, simulate
from ._disturbance import disturbance_inputs, scenario_loop
from ._kinds import KINDS
from ._scenario_runs import (
    fed_reference,
    read_scenario,
    scenario_record,
    scenario_reference,
    scenario_start,
)
from ._scenarios import Scenario

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "LoadedController",
    "arm_record",
    "controller_record",
    "load_controller",
    "scenario_reference",
    "toml_table",
]

FORMAT = 1
"""Version of the record; a reader refuses a record of a later version."""


def _canonical(value: Any) -> Any:
    """A JSON-ready form of a value with every float exact (``repr``), for hashing."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: _canonical(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if f.init and not f.name.startswith("_")
        }
    if isinstance(value, np.ndarray):
        return _canonical(value.tolist())
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, bool | str) or value is None:
        return value
    if isinstance(value, int | float | np.floating | np.integer):
        return repr(float(value))
    return repr(value)


def _sha256(value: Any) -> str:
    text = json.dumps(_canonical(value), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _planar_params(arm: Any) -> ArmParams | None:
    """The parameters of a planar arm (an ArmParams, or a planar arm built from one)."""
    arm = as_arm(arm)
    return arm.arm_params if arm.kind == "planar" else None


def _arm_hash(arm: Any) -> str:
    """The sha256 of what the model is made of: the planar arm's parameters, or the chain
    (geometry, inertias, limits) with the values (masses, gravity, payload) of any other."""
    params = _planar_params(arm)
    if params is not None:
        return _sha256(params)
    values = {k: np.asarray(v).tolist() for k, v in sorted(arm.theta_values().items())}
    return _sha256({"chain": getattr(arm, "chain", None), "theta": values})


def _plain(value: Any) -> Any:
    """``value`` as TOML/JSON can hold it (tuples as lists, numpy as floats); None if not."""
    if isinstance(value, bool | str):
        return value
    if isinstance(value, int | float | np.floating | np.integer):
        return float(value) if not isinstance(value, int | np.integer) else int(value)
    if isinstance(value, list | tuple | np.ndarray):
        items = [_plain(v) for v in value]
        return None if any(v is None for v in items) else items
    return None


def arm_record(
    arm: Any, urdf: str | Path | None = None, model: str | Path | None = None
) -> dict[str, Any]:
    """The arm of a record: the planar arm's parameters, or the URDF's path and sha256.

    ``urdf`` is the file a URDF arm was read from (an arm read from XML text has
    none: it is then loaded with ``arm=``). ``sha256`` is that of the model either
    way (see :func:`load_controller`); ``file_sha256`` that of the URDF file.
    ``model`` is the identified model file (``--model``) the arm was read from,
    recorded as ``model`` and ``model_sha256``: a chain's record is loaded through it.
    """
    params = _planar_params(arm)
    if params is not None:
        out: dict[str, Any] = {"type": "planar"}
        for f in dataclasses.fields(params):
            plain = _plain(getattr(params, f.name))
            if f.init and not f.name.startswith("_") and plain is not None:
                out[f.name] = plain
        out["sha256"] = _arm_hash(params)
        return out | _model_entries(model)
    out = {
        "type": "urdf",
        "robot": getattr(getattr(arm, "chain", None), "name", ""),
        "base_link": arm.base_link,
        "tip_link": arm.tip_link,
        "joints": list(arm.joint_names),
        "sha256": _arm_hash(arm),
    }
    if urdf is not None:
        p = Path(urdf).resolve()
        out["path"] = str(p)
        out["file_sha256"] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out | _model_entries(model)


def _model_entries(model: str | Path | None) -> dict[str, str]:
    if model is None:
        return {}
    p = Path(model).resolve()
    return {"model": str(p), "model_sha256": hashlib.sha256(p.read_bytes()).hexdigest()}


def controller_record(
    result: Any, *, urdf: str | Path | None = None, model: str | Path | None = None
) -> dict[str, Any]:
    """Everything the tuned controller of ``result`` (a :class:`TuningResult`) was verified
    as, JSON- and TOML-ready (None where it has no problem, or for a controller system
    its name, gains and arm only: such a system is not rebuilt from a file)."""
    problem = result.problem
    if problem is None:
        return {}
    kind = problem.kind
    n = problem.arm.n_links
    gains = dict(result.gains)
    rec: dict[str, Any] = {"format": FORMAT}
    if kind is None:
        rec["kind"] = "system"
        rec["system"] = problem.controller.name
    else:
        rec["kind"] = kind.name
        for k in kind.gains:  # a gain left out of tunable: the value it was verified with
            if k not in gains:
                gains[k] = problem._untuned(k)
    rec |= {k: [float(v) for v in np.ravel(g)] for k, g in gains.items()}
    if "fis" in gains:  # a tuned FIS: its numbers (fis_parameters of the start FIS's parts)
        rec["fis_parts"] = list(problem.fis_parts)
    rec["reference"] = problem.reference
    rec["reference_time"] = float(problem.reference_time)
    rec |= {k: _plain(v) for k, v in problem.structure().items()}
    rec["tau_max"] = [float(v) for v in problem.requirements.tau_limits(n)]
    if problem.sample_time is not None:  # absent: continuous time
        rec["sample_time"] = float(problem.sample_time)
    rec["arm"] = arm_record(problem.arm, urdf, model)  # a planar arm: its ArmParams
    req = problem.requirements
    rec["requirements"] = {
        f.name: plain
        for f in dataclasses.fields(req)
        if f.init and f.name != "extra" and (plain := _plain(getattr(req, f.name))) is not None
    }
    if req.extra:  # requirement objects of the user's own: what they asked, in words
        rec["requirements"]["extra"] = [
            {"requirement": r.label, "limit": _plain(r.limit)} for r in req.extra
        ]
    rec["scenarios"] = [scenario_record(sc) for sc in problem.scenarios]
    return rec


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return (
            repr(value)
            if math.isfinite(value)
            else ("nan" if value != value else ("inf" if value > 0 else "-inf"))
        )
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {type(value).__name__}")


def toml_table(name: str, record: Mapping[str, Any]) -> list[str]:
    """The lines of ``[name]`` holding ``record``: plain keys, then ``[name.<sub>]`` tables
    and ``[[name.<list>]]`` arrays of tables."""
    key = name if name.replace("_", "").isalnum() else json.dumps(name)
    lines = [f"[{key}]"]
    subs = []
    for k, v in record.items():
        if isinstance(v, Mapping):
            subs.append((f"[{key}.{k}]", [v]))
        elif isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
            subs.append((f"[[{key}.{k}]]", v))
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    for header, tables in subs:
        for table in tables:
            lines += ["", header]
            lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return lines


@dataclass(frozen=True)
class LoadedController:
    """A tuned controller read back from ``gains.toml`` or ``report.json``.

    Made by :func:`load_controller`, not by hand.

    Parameters
    ----------
    name : str
        Its name in the file (``"pid_quintic"``).
    kind : str
        The controller kind (``"pid"``).
    controller : ControllerIOSystem or DiscreteController
        The exact controller that was verified: the tuned gains as its
        parameters' defaults, its structure, torque limit and sample time.
    reference : Reference
        What it was fed in the first scenario (the step, or the quintic move
        to it); ``references`` holds one per scenario.
    references : tuple of Reference
        One per scenario: its trajectory, the step or quintic move, or a
        disturbance scenario's constant reference at its initial angles.
    arm : ArmParams or UrdfArm
        The arm it was tuned for.
    gains : dict
        Per-link gains by name.
    structure : dict
        The structure options under the factory's keyword names, with
        ``reference``, ``reference_time``, ``tau_max`` and ``sample_time``.
    requirements : dict
        The requirements it was verified against, as written.
    scenarios : tuple of dict
        Each scenario as written: name, amplitude, initial position, weight, a
        trajectory's values, a disturbance's torques (:meth:`scenario` makes
        the :class:`~controlarm.tune.Scenario` of one).
    """

    name: str
    kind: str
    controller: ControllerIOSystem | DiscreteController
    reference: Reference
    references: tuple[Reference, ...]
    arm: ArmLike
    gains: dict[str, tuple[float, ...]]
    structure: dict[str, Any]
    requirements: dict[str, Any]
    scenarios: tuple[dict[str, Any], ...]

    def closed_loop(self, scenario: int | None = None) -> ClosedLoop | SampledLoop:
        """The controller around its arm (:func:`controlarm.closed_loop`); with
        ``scenario`` (an index) the loop that scenario runs: with the disturbance
        inputs ``d[i]`` for a disturbance scenario."""
        if scenario is None:
            return closed_loop(as_arm(self.arm), self.controller)
        return scenario_loop(as_arm(self.arm), self.controller, (self.scenario(scenario),))

    def scenario(self, index: int = 0) -> Scenario:
        """The :class:`~controlarm.tune.Scenario` the controller was verified in (on the
        controller's arm: a scenario's own arm is not written)."""
        n = len(self.scenarios)
        if not isinstance(index, int | np.integer) or not -n <= index < n:
            raise ValueError(f"scenario must be an index below {n}, got {index!r}")
        return read_scenario(self.name, self.scenarios[index])

    def initial_state(self, scenario: int = 0) -> np.ndarray:
        """The closed loop's state at the start of the scenario: at rest at its initial
        position, or a disturbance scenario's held equilibrium
        (:func:`~._scenario_runs.scenario_start`)."""
        return scenario_start(self.closed_loop(scenario), self.scenario(scenario))

    def inputs(self, timepts: Any, scenario: int = 0) -> np.ndarray:
        """The inputs of :meth:`closed_loop` for ``scenario`` at ``timepts`` by label
        (``q_ref[i]``, the reference's derivatives where the controller reads them, a
        disturbance's ``d[i]`` from t = 0), shape (ninputs, N)."""
        return self._inputs(self.closed_loop(scenario), np.asarray(timepts, float), scenario)

    def _inputs(self, loop: Any, timepts: np.ndarray, scenario: int) -> np.ndarray:
        sc = self.scenario(scenario)
        if sc.disturbance is not None:
            return disturbance_inputs(sc, timepts, loop)
        return self.references[scenario].inputs_for(loop, timepts)

    def response(self, timepts: Any, scenario: int = 0) -> ct.TimeResponseData:
        """The scenario's run, as the tuner's verification simulated it: the exact loop
        (:meth:`closed_loop`) from :meth:`initial_state`, fed :meth:`inputs`
        (:func:`controlarm.simulate`).

        Parameters
        ----------
        timepts : array_like, shape (N,)
            Output times from 0, s.
        scenario : int
            The scenario's index (default the first).

        Returns
        -------
        control.TimeResponseData
        """
        loop = self.closed_loop(scenario)
        T = np.asarray(timepts, float)
        x0 = scenario_start(loop, self.scenario(scenario))
        return simulate(loop, T, self._inputs(loop, T, scenario), x0)


def _read(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(f"no such results file: {str(path)!r}") from None
    except IsADirectoryError:
        raise ValueError(
            f"{str(path)!r} is a directory: give its gains.toml or report.json"
        ) from None
    try:
        if p.suffix == ".json":
            data = json.loads(text)
            return {k: v.get("controller", {}) for k, v in data.items() if isinstance(v, dict)}
        return tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{str(path)!r} is not a results file: {exc}") from None


def _read_checked(where: str, path: str, what: str, digest_key: str, rec: Mapping) -> None:
    """The file ``path`` the record names (its ``what``) is readable and unchanged."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(
            f"{where}: its {what} {path!r} cannot be read ({exc.strerror}); pass the arm with arm="
        ) from None
    digest = hashlib.sha256(data).hexdigest()
    if digest != rec.get(digest_key):
        raise ValueError(
            f"{where} was tuned for a different arm: the {what} {path!r} has changed "
            f"(sha256 {digest[:12]}..., the file records {str(rec.get(digest_key))[:12]}...)"
        )


def _model_arm(where: str, rec: Mapping[str, Any]) -> ArmLike:
    """The identified arm of a record tuned with ``--model``: the model file, over its
    URDF for a chain (both as recorded, unchanged)."""
    from ..identify import load_model

    _read_checked(where, rec["model"], "model file", "model_sha256", rec)
    urdf = rec.get("path")
    if urdf is not None:
        _read_checked(where, urdf, "URDF", "file_sha256", rec)
    return load_model(rec["model"], urdf=urdf, name="arm")


def _load_arm(where: str, rec: Mapping[str, Any], given: ArmLike | None) -> ArmLike:
    if given is not None:
        arm = given
    elif rec.get("model") is not None:  # tuned with --model: the identified arm
        arm = _model_arm(where, rec)
    elif rec.get("type") == "planar":
        fields_ = {k: v for k, v in rec.items() if k not in ("type", "sha256")}
        arm = planar_arm(ArmParams(**fields_), name="arm")
    elif rec.get("type") == "urdf":
        path = rec.get("path")
        if path is None:
            raise ValueError(
                f"{where} was tuned on a URDF arm read from text, not a file: pass it, "
                "load_controller(..., arm=urdf_arm(...))"
            )
        _read_checked(where, path, "URDF", "file_sha256", rec)
        arm = urdf_arm(
            path, name="arm", base_link=rec.get("base_link"), tip_link=rec.get("tip_link")
        )
    else:
        raise ValueError(f"{where}: unknown arm type {rec.get('type')!r}")
    digest = _arm_hash(arm)
    if digest != rec.get("sha256"):
        raise ValueError(
            f"{where} was tuned for a different arm: sha256 {str(rec.get('sha256'))[:12]}... "
            f"in the file, {digest[:12]}... of the arm {'given' if given is not None else 'read'}"
        )
    return arm


def load_controller(
    path: str | Path, name: str, *, arm: ArmLike | None = None
) -> LoadedController:
    """The tuned controller ``name`` of a results file, exactly as it was verified.

    Parameters
    ----------
    path : str or Path
        ``gains.toml`` or ``report.json`` from ``python -m controlarm.tune --out
        DIR`` (or from :func:`~controlarm.tune._report.gains_toml`).
    name : str
        The controller's name in the file: its table (``"pid_quintic"``).
    arm : ArmParams or UrdfArm, optional
        The arm to use; by default the one the file records (the planar
        arm's parameters, the URDF file at its recorded path, or for gains
        tuned with ``--model`` the identified model file at its recorded
        path over that URDF). Either way its sha256 must be the file's.

    Returns
    -------
    LoadedController
        ``.controller`` (the exact controller, the tuned gains as its
        parameters' defaults), ``.reference`` (what it was fed: the step or
        the quintic move), ``.arm``, ``.gains``, ``.structure`` and
        ``.closed_loop()``.

    Raises
    ------
    FileNotFoundError
        When ``path`` does not exist.
    ValueError
        When ``name`` is not in the file (the message lists the names), the
        record is not a whole controller (a file from before records were
        whole, or a controller system), or the arm is not the one it was
        tuned for (sha256 mismatch).

    Examples
    --------
    A round trip without tuning: Table 3's PD written as a result, read back.

    >>> import tempfile, pathlib, controlarm
    >>> import numpy as np
    >>> from controlarm.tune import TuningProblem
    >>> from controlarm.tune._load import controller_record, toml_table
    >>> from types import SimpleNamespace
    >>> problem = TuningProblem(controller="pd")
    >>> result = SimpleNamespace(problem=problem, gains=controlarm.PAPER_GAINS["pd"])
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "gains.toml"
    >>> _ = path.write_text("\\n".join(toml_table("pd", controller_record(result))))
    >>> loaded = controlarm.load_controller(path, "pd")
    >>> loaded.kind, loaded.structure["derivative"], loaded.structure["tau_max"]
    ('pd', 'measurement', (100.0, 100.0, 100.0))
    >>> bool(np.all(loaded.controller.params["pd.kp"] == controlarm.PAPER_GAINS["pd"]["kp"]))
    True
    """
    data = _read(path)
    where = f"{Path(path).name} [{name}]"
    if name not in data:
        names = sorted(data)
        raise ValueError(
            f"{where}: no controller {name!r} in {str(path)!r} (it has {names})"
            f"{did_you_mean(name, names)}"
        )
    rec = data[name]
    if not isinstance(rec, Mapping) or "kind" not in rec:
        raise ValueError(
            f"{where} holds gains only, not the whole controller (written before records "
            "were whole): tune again to rebuild it"
        )
    if int(rec.get("format", 1)) > FORMAT:
        raise ValueError(f"{where} is of a later format ({rec['format']}) than this controlarm")
    if rec["kind"] not in KINDS:
        what = (
            f"the controller system {rec.get('system')!r}"
            if rec["kind"] == "system"
            else (f"the unknown kind {rec['kind']!r}")
        )
        raise ValueError(
            f"{where} was tuned as {what}: its gains are in the file, the system is not; "
            "set them as its parameters"
        )
    kind = KINDS[rec["kind"]]
    own_arm = _load_arm(where, rec.get("arm", {}), arm)
    gains = {k: tuple(float(v) for v in rec[k]) for k in kind.gains}
    options = {k: rec[k] for k in kind.options if k in rec}
    tau_max = tuple(float(v) for v in rec["tau_max"])
    sample_time = rec.get("sample_time")
    fis = _record_fis(where, kind, rec)
    ctrl = kind.build(
        own_arm,
        gains,
        tau_max=tau_max,
        smooth=0.0,
        sample_time=sample_time,
        fis_options={"fis": fis} if fis is not None else None,
        **options,
    )
    scenarios = tuple(dict(sc) for sc in rec.get("scenarios", ()))
    refs = tuple(fed_reference(rec, read_scenario(where, sc)) for sc in scenarios)
    structure = {
        "reference": rec["reference"],
        "reference_time": float(rec["reference_time"]),
        **kind.structure(**options),
        "tau_max": tau_max,
        "sample_time": sample_time,
    }
    return LoadedController(
        name=name,
        kind=kind.name,
        controller=ctrl,
        reference=refs[0],
        references=refs,
        arm=own_arm,
        gains=gains,
        structure=structure,
        requirements=dict(rec.get("requirements", {})),
        scenarios=scenarios,
    )


def _record_fis(where: str, kind: Any, rec: Mapping[str, Any]) -> Any:
    """The tuned FIS of a record (its ``fis`` numbers and ``fis_parts``), or None."""
    if "fis" not in rec:
        return None
    from ..fuzzy import fis_parameters, paper_fis, with_parameters

    parts = list(rec.get("fis_parts", ()))
    if not kind.fis_parts or not parts or not set(parts) <= set(kind.fis_parts):
        raise ValueError(
            f"{where}: 'fis' needs 'fis_parts' naming parts of the {kind.name} kind's FIS "
            f"{kind.fis_parts}, got {parts!r}"
        )
    start = paper_fis()  # the kind's start FIS (see tune._fis_tuning.start_fis)
    spec = fis_parameters(start, mf="mf" in parts, rules="rules" in parts)
    try:
        return with_parameters(start, rec["fis"], spec=spec)
    except ValueError as exc:
        raise ValueError(f"{where}: fis: {exc}") from None
