"""Ray, for the commands that spread over a cluster (the ``ray`` extra).

``mm-envs train --backend rllib``, ``mm-envs benchmark --ray``, ``mm-envs roa --ray`` and
``mm-envs sweep`` connect through :func:`ray_session`: ``--address ADDR`` joins a running
cluster (``auto``: the one this machine belongs to, started by ``ray start``; a
``host:port`` of its head; ``ray://host:10001`` through Ray Client), no address starts a
local instance on this machine, without a dashboard. Ray 2.60's own servers of a local
instance (GCS, raylet, the core workers) listen on every interface on ephemeral ports,
guarded by Ray's token authentication (docs/cluster.md, "What a local instance exposes").
Every node needs this package installed (docs/cluster.md).
"""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterator
from typing import Any

from mm_envs.core._extras import require

__all__ = ["ray_module", "ray_session"]


def ray_module() -> Any:
    """The ``ray`` module, or an error naming the extra that installs it."""
    return require("ray", "ray", "running on Ray")


# how long a cluster's head may take to accept a connection before --address is refused
CONNECT_TIMEOUT_S = 5.0


def _check_reachable(address: str) -> None:
    """Refuse a ``host:port`` (or ``ray://host:port``) at which nothing accepts a TCP
    connection within :data:`CONNECT_TIMEOUT_S`: ``ray.init`` would retry for minutes."""
    hostport = address.removeprefix("ray://")
    if address == "auto" or "://" in hostport:
        return  # "auto" is resolved by Ray from this machine's session files, at once
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ValueError(f"address (--address) must be 'auto', host:port or ray://host:port, got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise ValueError(
            f"address (--address) {address!r}: nothing accepts connections at {host}:{port} "
            f"({exc.strerror or exc}); start the cluster's head with 'ray start --head', or leave out --address "
            "for a local instance"
        ) from None


@contextlib.contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None) -> Iterator[Any]:
    """Ray, initialised for the ``with`` block: a running instance as it is (this process
    already joined one), else the cluster at ``address``, else a local instance of
    ``num_cpus`` CPUs (default: all). An instance this call started is shut down at the end.

    :param address: ``auto``, ``host:port`` or ``ray://host:port`` of a running cluster;
        ``None`` for a local instance.
    :param num_cpus: CPUs of a local instance (refused with an address: a cluster's nodes
        declare their own).
    :return: the ``ray`` module.
    """
    ray = ray_module()
    if address is not None and (not isinstance(address, str) or not address.strip()):
        raise ValueError(f"address (--address) must be 'auto', host:port or ray://host:port, got {address!r}")
    if num_cpus is not None and (isinstance(num_cpus, bool) or not isinstance(num_cpus, int) or num_cpus < 1):
        raise ValueError(f"num_cpus must be a positive integer, got {num_cpus!r}")
    if address is not None and num_cpus is not None:
        raise ValueError("num_cpus is for a local Ray instance; a cluster at --address has its own CPUs")
    if ray.is_initialized():
        yield ray
        return
    if address is not None:
        _check_reachable(address)
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
    if address is None:
        kwargs["num_cpus"] = num_cpus
    try:
        ray.init(address=address, **kwargs)
    except ConnectionError as exc:
        raise ValueError(f"address (--address) {address!r}: no Ray cluster reachable ({exc})") from None
    try:
        yield ray
    finally:
        ray.shutdown()
