"""A tuning problem from dotted settings (a TOML file's, the command line's)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from ..arm import ArmParams, as_arm
from ._kinds import KINDS
from ._scenarios import Scenario
from ._settings import scenarios_from_tables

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
    urdf = settings.pop("urdf", None)
    tip = settings.pop("urdf_tip_link", None)
    arm_changes = {k[4:]: v for k, v in settings.items() if k.startswith("arm.")}
    rest = {k: v for k, v in settings.items() if not k.startswith("arm.")}
    if urdf is not None:
        if arm_changes:
            raise ValueError(
                f"the arm is read from the URDF {str(urdf)!r}: [arm] settings "
                f"{sorted(arm_changes)} do not apply to it"
            )
        try:
            problem = cls.for_urdf(urdf, tip_link=tip, controller=controller)
        except (OSError, ValueError) as exc:
            raise ValueError(f"urdf {str(urdf)!r}: {exc}") from None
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
    return problem.with_changes(rest)
