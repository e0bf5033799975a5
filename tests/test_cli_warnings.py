"""The commands print controlarm's warnings as one line: no file, line number or source."""

import warnings

import pytest

from controlarm._cli import one_line_warnings
from controlarm.blocks._codegen import CodegenNotice


def _warn_like_the_package():
    # as _ipopt does: the notice points at a line of library code
    warnings.warn(
        "controlarm: compiling the tuning NLP (8.8 MB of C, -O0)", CodegenNotice, stacklevel=2
    )


def test_a_notice_is_its_message_alone(capsys, monkeypatch):
    others = []
    monkeypatch.setattr(warnings, "showwarning", lambda *a, **k: others.append(a))
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        with one_line_warnings():
            _warn_like_the_package()
            warnings.warn("numpy's warning", RuntimeWarning, stacklevel=1)
    assert capsys.readouterr().err.splitlines() == [
        "controlarm: compiling the tuning NLP (8.8 MB of C, -O0)"
    ]
    # another library's warning goes to the handler that was there
    assert [(str(a[0]), a[1]) for a in others] == [("numpy's warning", RuntimeWarning)]


def test_the_handler_is_restored_and_the_commands_use_it(capsys):
    before = warnings.showwarning
    with pytest.raises(RuntimeError), one_line_warnings():
        raise RuntimeError
    assert warnings.showwarning is before
    import controlarm.identify._cli as identify
    import controlarm.paper._cli as paper
    import controlarm.tune._cli as tune

    for module in (tune, paper, identify):  # decorated: the wrapper keeps main's name
        assert module.main.__wrapped__.__name__ == "main"
