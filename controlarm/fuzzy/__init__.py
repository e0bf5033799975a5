"""Fuzzy inference with MATLAB ``evalfis`` semantics.

The system is a frozen value (:class:`FIS` with :class:`Variable`,
:class:`MembershipFunction` and :class:`Rule`), read from and written to
MATLAB's ``.fis`` text format. One definition of every membership function
and of the inference serves three evaluations:

* :func:`evalfis`: numpy, many points at once;
* :func:`evalfis_scalar`: one point with plain floats, for per-step use;
* :func:`evalfis_casadi` / :func:`casadi_function`: CasADi expressions, for
  the compiled closed loop and for tuning.

Its numbers are a flat, named, constrained vector (:func:`fis_parameters`,
:func:`with_parameters`), the FIS a CasADi function of them
(:func:`fis_function`), and :func:`fit` fits them to samples.

Examples
--------
>>> from controlarm.fuzzy import evalfis, paper_fis
>>> float(evalfis(paper_fis(), [0.5, 0.5]))
0.5
"""

from ._fisfile import FISFormatError, format_fis, parse_fis, read_fis, write_fis
from ._fit import FitResult, fis_function, fit, with_parameters
from ._inference import (
    DEFAULT_NUM_POINTS,
    NoRuleFiredWarning,
    casadi_function,
    defuzz,
    evalfis,
    evalfis_casadi,
    evalfis_scalar,
)
from ._membership import (
    INPUT_MF_TYPES,
    SUGENO_MF_TYPES,
    dsigmf,
    evalmf,
    gauss2mf,
    gaussmf,
    gbellmf,
    pimf,
    psigmf,
    sigmf,
    smf,
    trapmf,
    trimf,
    zmf,
)
from ._model import FIS, MembershipFunction, Rule, Variable
from ._paper import paper_fis
from ._parameters import FISParameters, fis_parameters
from ._plot import plot_surface

__all__ = [
    "DEFAULT_NUM_POINTS",
    "FIS",
    "INPUT_MF_TYPES",
    "SUGENO_MF_TYPES",
    "FISFormatError",
    "FISParameters",
    "FitResult",
    "MembershipFunction",
    "NoRuleFiredWarning",
    "Rule",
    "Variable",
    "casadi_function",
    "defuzz",
    "dsigmf",
    "evalfis",
    "evalfis_casadi",
    "evalfis_scalar",
    "evalmf",
    "fis_function",
    "fis_parameters",
    "fit",
    "format_fis",
    "gauss2mf",
    "gaussmf",
    "gbellmf",
    "paper_fis",
    "parse_fis",
    "pimf",
    "plot_surface",
    "psigmf",
    "read_fis",
    "sigmf",
    "smf",
    "trapmf",
    "trimf",
    "with_parameters",
    "write_fis",
    "zmf",
]
