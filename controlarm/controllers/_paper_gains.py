"""Table 3 of the paper: the gains found there by trial and error."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from types import MappingProxyType

__all__ = ["PAPER_GAINS", "PaperGains"]


class PaperGains(Mapping[str, Mapping[str, tuple[float, ...]]]):
    """Table 3 as read-only presets, keyed by the factory that takes them.

    ``pid(**PAPER_GAINS["pid"])``, ``pd(**PAPER_GAINS["pd"])``,
    ``fuzzy_pd(**PAPER_GAINS["fuzzy_pd"])`` (the paper's FLC). The fuzzy
    entry holds the input scaling gains ``kp`` and ``kd``; the paper gives no
    output gain (see :func:`controlarm.fuzzy_pd` for the default ``ku``).

    Parameters
    ----------
    gains : mapping of str to mapping of str to tuple of float
        The presets; stored read-only.

    Examples
    --------
    >>> from controlarm import PAPER_GAINS
    >>> list(PAPER_GAINS)
    ['pid', 'pd', 'fuzzy_pd']
    >>> PAPER_GAINS["fuzzy_pd"]["kp"]
    (20.0, 67.0, 65.0)
    """

    __slots__ = ("_gains",)
    _gains: Mapping[str, Mapping[str, tuple[float, ...]]]

    def __init__(self, gains: Mapping[str, Mapping[str, tuple[float, ...]]]):
        frozen = {k: MappingProxyType(dict(v)) for k, v in gains.items()}
        object.__setattr__(self, "_gains", MappingProxyType(frozen))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("PAPER_GAINS is read-only")

    def __getitem__(self, key: str) -> Mapping[str, tuple[float, ...]]:
        return self._gains[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._gains)

    def __len__(self) -> int:
        return len(self._gains)

    def __repr__(self) -> str:
        plain = {k: dict(v) for k, v in self._gains.items()}
        return f"PAPER_GAINS({plain!r})"


PAPER_GAINS = PaperGains(
    {
        "pid": {
            "kp": (90.0, 100.0, 75.0),
            "ki": (1.0, 1.0, 1.0),
            "kd": (90.0, 15.0, 15.0),
        },
        "pd": {
            "kp": (76.599, 205.0, 60.795),
            "kd": (21.999, 13.799, 8.549),
        },
        "fuzzy_pd": {
            "kp": (20.0, 67.0, 65.0),
            "kd": (9.275, 13.275, 11.975),
        },
    }
)
"""Table 3 as read-only presets: ``pid(**PAPER_GAINS["pid"])``, ``pd(**PAPER_GAINS["pd"])``.

The ``"fuzzy_pd"`` entry (the paper's FLC) holds the input scaling gains
``kp`` and ``kd``; the paper gives no output gain (see
:func:`controlarm.fuzzy_pd` for the default ``ku``).
"""
