"""Ray, for the commands that spread over a cluster (the ``ray`` extra).

``mm-envs train --backend rllib``, ``mm-envs benchmark --ray``, ``mm-envs roa --ray`` and
``mm-envs sweep`` connect through :func:`ray_session`: ``--address ADDR`` joins a running
cluster (``auto``: the one this machine belongs to, started by ``ray start``; a
``host:port`` of its head; ``ray://host:10001`` through Ray Client), no address starts a
local instance on this machine, without a dashboard. Ray 2.60's own servers of a local
instance (GCS, raylet, the core workers) listen on every interface on ephemeral ports,
guarded by Ray's token authentication (docs/cluster.md, "What a local instance exposes").
Every node needs this package installed (docs/cluster.md).

:func:`run_tasks` runs one module-level function over many argument tuples as Ray tasks of
one CPU each (the benchmark's (policy, suite, chunk) units, the region-of-attraction
batches), returned in order; :func:`task_policy` rebuilds a policy in a task.
"""

from __future__ import annotations

import contextlib
import socket
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from baselines.policies import make_policy
from mm_envs.core._extras import require
from mm_envs.eval.policy import Policy

__all__ = ["TaskSetupError", "check_ray_flags", "ray_module", "ray_session", "run_tasks", "task_policy"]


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


class TaskSetupError(ValueError):
    """A Ray task could not set itself up on its node (e.g. a checkpoint missing there)."""


def task_policy(policy: str | Policy, seed: int) -> Policy:
    """The policy a task runs: a :class:`Policy` as it is (sent pickled to a Ray worker), a
    spec rebuilt with :func:`baselines.policies.make_policy` (in every task: a checkpoint loads in some 0.03 s
    once torch is imported, and nothing carries over from another task).

    :param policy: the policy or its spec.
    :param seed: seed of the random policies.
    """
    if isinstance(policy, Policy):
        return policy
    try:
        return make_policy(policy, seed=seed)
    except Exception as exc:  # noqa: BLE001 - it was built on the driver: this node lacks something
        raise TaskSetupError(
            f"policy {policy!r} cannot be built on a Ray worker ({type(exc).__name__}: {exc}); "
            "a checkpoint or module must be reachable from every node"
        ) from None


def _call_on_node(fn: Callable[..., Any], *args: Any) -> tuple[Any, str]:
    """Body of every Ray task: ``fn(*args)`` in one torch thread, and the id of the node that ran it."""
    torch = sys.modules.get("torch")  # loaded by a pickled policy; never imported for a policy without it
    if torch is not None:
        torch.set_num_threads(1)
    return fn(*args), ray_module().get_runtime_context().get_node_id()


def run_tasks(
    fn: Callable[..., Any],
    calls: Sequence[tuple[Any, ...]],
    address: str | None = None,
    on_done: Callable[[int], None] | None = None,
    cost: Sequence[float] | None = None,
) -> tuple[list[Any], dict[str, Any]]:
    """``fn(*args)`` for every ``args`` of ``calls``, each a Ray task of one CPU, returned in
    the order of ``calls`` whatever the order they run and finish in.

    Every argument object (a pickled policy, the env options) is sent once however many
    tasks share it. A :class:`TaskSetupError` of a task is raised as it is; the tasks
    still pending are cancelled when one fails.

    :param fn: a module-level function (Ray pickles it by reference).
    :param calls: the arguments of each task.
    :param address: the Ray cluster (:func:`baselines.distributed.ray_session`; ``None``: this
        process's instance, else a local one).
    :param on_done: called with the number of finished tasks after each one finishes.
    :param cost: an estimate of each task's cost: the dearest are submitted first, so
        that no long task starts last (default: in order).
    :return: (the results, ``tasks``, ``cluster_cpus``, ``nodes`` (ids of the nodes that
        ran tasks) and ``ray_start_s``).
    """
    t0 = time.time()
    with ray_session(address) as ray:
        started = time.time() - t0
        remote = ray.remote(num_cpus=1)(_call_on_node)
        sent: dict[int, Any] = {}

        def ref(arg: Any) -> Any:
            if arg is None or isinstance(arg, (str, int, float, bool)):
                return arg
            if id(arg) not in sent:
                sent[id(arg)] = ray.put(arg)
            return sent[id(arg)]

        order = range(len(calls)) if cost is None else sorted(range(len(calls)), key=lambda k: -cost[k])
        index = {remote.remote(fn, *(ref(a) for a in calls[k])): k for k in order}
        refs = list(index)
        results: list[Any] = [None] * len(refs)
        nodes: set[str] = set()
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for r in done:
                    try:
                        value, node = ray.get(r)
                    except ray.exceptions.RayTaskError as exc:
                        if isinstance(exc.cause, TaskSetupError):
                            raise TaskSetupError(str(exc.cause)) from None
                        raise
                    results[index[r]] = value
                    nodes.add(node)
                    if on_done is not None:
                        on_done(len(refs) - len(pending))
        finally:
            for r in pending:
                ray.cancel(r)
        cpus = ray.cluster_resources().get("CPU", 0.0)
    info = {
        "tasks": len(refs),
        "cluster_cpus": int(cpus) if float(cpus).is_integer() else cpus,
        "nodes": sorted(nodes),
        "ray_start_s": round(started, 2),
    }
    return results, info


def check_ray_flags(ray: bool, address: str | None) -> None:
    """Refuse ``--address`` without ``--ray``.

    :param ray: ``--ray`` given.
    :param address: ``--address``.
    """
    if address is not None and not ray:
        raise ValueError(f"--address {address} needs --ray: it names the Ray cluster to run the tasks on")
