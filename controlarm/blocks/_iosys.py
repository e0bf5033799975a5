"""python-control face of a :class:`SymbolicBlock`.

:class:`CasadiIOSystem` is a ``control.NonlinearIOSystem`` whose update and
output functions evaluate the block's compiled CasADi functions through
preallocated buffers (about a microsecond per call instead of tens through
the ordinary CasADi call path), so it composes with ``control.interconnect``
and simulates with ``control.input_output_response`` like any other system.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import control as ct
import numpy as np

from ._block import SymbolicBlock
from ._buffer import BufferedFunction

__all__ = ["CasadiIOSystem"]


class CasadiIOSystem(ct.NonlinearIOSystem):
    """A ``control.NonlinearIOSystem`` backed by a :class:`SymbolicBlock`.

    Parameters
    ----------
    block : SymbolicBlock
        The symbolic definition.
    **kwargs
        Passed to ``control.NonlinearIOSystem`` (no ``name``, ``inputs``,
        ``outputs``, ``states`` or ``params``: those come from the block).

    Notes
    -----
    Parameters are keyed ``"<block name>.<key>"``, so blocks in one
    interconnected system never read each other's values even though
    ``control.interconnect`` merges all parameters into one dictionary.
    A key given to this system that belongs to no block raises ``ValueError``
    when the system is the top level of a simulation.
    """

    def __init__(self, block: SymbolicBlock, **kwargs: Any):
        for key in ("name", "inputs", "outputs", "states", "params"):
            if key in kwargs:
                raise TypeError(f"CasadiIOSystem takes {key!r} from its block, not as a keyword")
        self.block = block
        self._rhs_eval = BufferedFunction(block.update)
        self._out_eval = BufferedFunction(block.out)
        self._pvec = block.param_vector()
        states = block.state_outputs()
        # outputs that are the states in order (the arm): return them without a call
        self._outputs_are_states = block.noutputs <= block.nstates and all(
            states.get(i) == i for i in range(block.noutputs)
        )
        kw: dict[str, Any] = {
            "inputs": list(block.inputs),
            "outputs": list(block.outputs),
            "name": block.name,
            "params": block.default_params(),
        }
        if block.nstates:
            kw["states"] = list(block.states)
            updfcn = self._updfcn
        else:
            updfcn = None
        super().__init__(updfcn, self._outfcn, **kw, **kwargs)

    # python-control calls these with the merged params of a whole diagram,
    # so foreign keys are expected here and simply not read.
    def _updfcn(self, t, x, u, params):
        return self._rhs_eval.vector(t, x, u, self.block.param_vector(params, strict=False))

    def _outfcn(self, t, x, u, params):
        return self._out_eval.vector(t, x, u, self.block.param_vector(params, strict=False))

    def _update_params(self, params: Mapping[str, Any] | None) -> None:
        super()._update_params(params)
        self._pvec = self.block.param_vector(self._current_params, strict=False)

    def _rhs(self, t, x, u):
        return self._rhs_eval.vector(t, x, u, self._pvec)

    def _out(self, t, x, u):
        if self._outputs_are_states:
            return np.array(x[: self.noutputs], dtype=float)
        return self._out_eval.vector(t, x, u, self._pvec)
