"""A Dask scheduler address, checked and tried before a study is sent there."""

from __future__ import annotations

import socket
from urllib.parse import urlsplit

from drrs.checks import ArgumentTypeError as ArgumentTypeError
from drrs.checks import check_int as check_int
from drrs.checks import check_lag as check_lag
from drrs.checks import check_params as check_params
from drrs.checks import check_real as check_real
from drrs.errors import ConfigError
from drrs.parsing import MAX_MAGNITUDE as MAX_MAGNITUDE
from drrs.parsing import MAX_NUMBER_TEXT as MAX_NUMBER_TEXT
from drrs.parsing import parse_number as parse_number
from drrs.parsing import parse_vector as parse_vector

#: Schemes of Dask scheduler addresses.
SCHEDULER_SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")


def check_scheduler(address: str | None, *, connect_timeout: float = 2.0) -> str | None:
    """Check a ``--scheduler`` value before any work starts.

    ``None``, ``"none"`` (local processes) and ``"local"`` (a Dask
    LocalCluster) are accepted as they are; anything else must be a Dask
    scheduler address ``tcp://host:port`` (or ``tls://``, or ``host:port``,
    read as ``tcp://``) that accepts a connection within ``connect_timeout``.

    Returns
    -------
    str or None
        ``None`` for local processes, ``"local"``, or the full address.

    Raises
    ------
    ConfigError
        For an address that is malformed, is a dashboard (``http://``), or
        cannot be reached; one line naming the address.
    """
    if address is None or address.strip().lower() == "none":
        return None
    a = address.strip()
    if a.lower() == "local":
        return "local"
    usage = "give 'local' or a scheduler address such as tcp://127.0.0.1:8786"
    if "://" not in a:
        a = "tcp://" + a
    try:
        parts = urlsplit(a)
        port = parts.port
    except ValueError:
        raise ConfigError(f"--scheduler {address!r} is not a scheduler address; {usage}") from None
    if parts.scheme in ("http", "https"):
        raise ConfigError(
            f"--scheduler {address!r} is a web address (the Dask dashboard?); the scheduler "
            f"listens on tcp://, by default port 8786: {usage}"
        )
    if parts.scheme not in SCHEDULER_SCHEMES:
        raise ConfigError(f"--scheduler {address!r}: unknown scheme {parts.scheme!r}; {usage}")
    host = parts.hostname
    if not host or port is None or parts.path not in ("", "/") or parts.query:
        raise ConfigError(f"--scheduler {address!r} is not a scheduler address; {usage}")
    if parts.scheme in ("tcp", "tls"):
        try:
            with socket.create_connection((host, port), timeout=connect_timeout):
                pass
        except OSError as exc:
            raise ConfigError(
                f"cannot reach the Dask scheduler at {address!r} "
                f"({exc.strerror or exc or 'timed out'}); is it running?"
            ) from None
    return a
