"""A tuning problem from dotted settings (a TOML file's, the command line's)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from ..arm import ArmParams, as_arm
from ._kinds import KINDS
from ._physical import urdf_bounds
from ._scenarios import Scenario
from ._settings import scenarios_from_tables
from ._uncertainty import Uncertainty

__all__ = ["problem_from_settings"]


def problem_from_settings(
    cls: Any, settings: Mapping[str, Any], controller: str | None = None
) -> Any:
    """``cls.from_settings(settings, controller=controller)`` (see
    :meth:`~controlarm.tune.TuningProblem.from_settings`)."""
    settings = dict(settings)
    given = settings.pop("controller", None)
    if given is not None and controller is not None and given != controller:
        raise ValueError(
            f"controller {controller!r} conflicts with the settings' controller = {given!r}"
        )
    controller = controller or given or "pid"
    if controller in KINDS:  # the kind's default problem, where the settings are silent
        settings = {**KINDS[controller].defaults, **settings}
    scen = settings.pop("scenarios", None)
    model = settings.pop("model", None)
    urdf = settings.pop("urdf", None)
    tip = settings.pop("urdf_tip_link", None)
    arm_changes = {k[4:]: v for k, v in settings.items() if k.startswith("arm.")}
    rest = {k: v for k, v in settings.items() if not k.startswith("arm.")}
    if model is not None:
        problem = _on_model(cls, model, urdf, controller, arm_changes)
        if not any(k == "uncertainty" or k.startswith("uncertainty.") for k in rest):
            rest["uncertainty"] = Uncertainty.from_model(model)  # the estimate's own box
    elif urdf is not None:
        if arm_changes:
            raise ValueError(
                f"the arm is read from the URDF {str(urdf)!r}: [arm] settings "
                f"{sorted(arm_changes)} do not apply to it"
            )
        try:
            problem = cls.for_urdf(urdf, tip_link=tip, controller=controller)
        except (OSError, ValueError) as exc:
            hint = " (urdf_tip_link in a file, --tip-link LINK on the command line)"
            raise ValueError(
                f"urdf {str(urdf)!r}: {exc}{hint if 'tip_link' in str(exc) else ''}"
            ) from None
    else:
        arm = ArmParams.paper().replace(**arm_changes) if arm_changes else ArmParams.paper()
        n = arm.n_links
        problem = cls(
            controller=controller,
            arm=as_arm(arm),
            scenarios=(Scenario(amplitude=(1.0,) * n, initial=(0.0,) * n),),
        )
    if scen is not None:
        problem = replace(problem, scenarios=scenarios_from_tables(scen, problem.arm))
    problem = problem.with_changes(rest)
    if problem.arm.kind != "planar":  # its bounds from its physics at the final settings
        keys = {k.split(".", 1)[1] for k in rest if k.startswith("bounds.")}
        given = dict(rest["bounds"]) if isinstance(rest.get("bounds"), dict) else {}
        given |= {k: problem.bounds[k] for k in keys if k in problem.bounds}
        problem = replace(
            problem,
            bounds=urdf_bounds(
                problem.arm, problem.scenarios, problem.solver, problem.sample_time, given
            ),
        )
    return problem


def _on_model(cls: Any, model: Any, urdf: Any, controller: str, arm_changes: dict) -> Any:
    """The problem on an identified model's arm (``model``: a file of
    :func:`controlarm.identify.write_model`; a chain's URDF is ``urdf`` or the file's)."""
    from ..identify import load_model

    if arm_changes:
        raise ValueError(
            f"the arm is the identified model {str(model)!r}: [arm] settings "
            f"{sorted(arm_changes)} do not apply to it"
        )
    try:
        arm = load_model(model, urdf=urdf)
    except (OSError, ValueError, TypeError) as exc:
        raise ValueError(f"model: {exc}") from None
    if arm.kind != "planar":
        return cls.for_urdf(arm, controller=controller)
    if urdf is not None:
        raise ValueError(f"model {str(model)!r} is a planar arm: it takes no urdf ({urdf!r})")
    n = arm.n_links
    return cls(
        controller=controller,
        arm=arm,
        scenarios=(Scenario(amplitude=(1.0,) * n, initial=(0.0,) * n),),
    )
