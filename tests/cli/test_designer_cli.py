"""``flexctl designer`` argument handling (the server itself is tested in tests/designer)."""

from __future__ import annotations

import pytest

from flexctl.cli import build_parser, main


def test_defaults_bind_localhost() -> None:
    args = build_parser().parse_args(["designer", "--no-browser"])
    assert args.host == "127.0.0.1" and args.port == 5006 and args.loop == "balloon"


@pytest.mark.parametrize(
    ("argv", "msg"),
    [
        (["designer", "--loop", "s+(", "--no-browser"], "expression"),
        (["designer", "--loop", "ets6-foo", "--no-browser"], "loop.axis"),
        (["designer", "--port", "70000", "--no-browser"], "--port"),
    ],
)
def test_bad_arguments_are_one_line_errors(
    argv: list[str], msg: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexctl: error:") and msg in err and err.count("\n") == 1
