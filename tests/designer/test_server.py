"""The designer server binds 127.0.0.1 unless told otherwise, and checks its arguments."""

from __future__ import annotations

import pytest

from flexctl.designer.server import serve, url_for
from flexctl.errors import FlexctlError


def test_binds_localhost_by_default(capsys: pytest.CaptureFixture[str]) -> None:
    server = serve("balloon", port=0, show=False, start=False)
    try:
        sockets = [s.getsockname() for s in server._http._sockets.values()]
        assert sockets and all(addr[0] == "127.0.0.1" for addr in sockets)
        out = capsys.readouterr().out
        assert url_for("127.0.0.1", server.port) in out
    finally:
        server.stop()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"loop": "ets6-foo"}, "loop.axis"),
        ({"loop": "1/(s+"}, "expression"),
        ({"port": -1}, "--port"),
        ({"host": "bad host"}, "--host"),
    ],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    args = {"loop": "balloon", "port": 0, "show": False, "start": False} | kwargs
    loop = args.pop("loop")
    with pytest.raises(FlexctlError, match=match):
        serve(loop, **args)


def test_port_in_use_is_a_one_line_error() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(FlexctlError, match="--port: cannot listen"):
            serve("balloon", port=port, show=False, start=False)
