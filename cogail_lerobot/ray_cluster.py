"""Ray, the optional engine that spreads the project's work over a cluster: importing it and joining one.

Nothing else in the package imports Ray, so it stays an extra (``pip install 'lerobot_policy_cogail[ray]'``)
that only ``cogail reproduce --backend ray`` and ``env.backend=ray`` ask for.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from types import ModuleType

CONNECT_TIMEOUT_S = 5.0
"""How long a cluster's host:port may take to answer before it counts as unreachable (Ray itself keeps
retrying for minutes)."""
SUBREAPER = "kill_child_processes_on_worker_exit_with_raylet_subreaper"
"""Ray's setting that ends the processes a worker started when the worker ends, however it ends."""
INSTALL_HINT = "pip install 'lerobot_policy_cogail[ray]' (or: pip install 'ray[tune]>=2.9')"


class RayUnavailable(RuntimeError):
    """Ray is not installed, or the cluster asked for cannot be reached."""


def import_ray(feature: str) -> ModuleType:
    """The ``ray`` module, or ``RayUnavailable`` naming ``feature`` and how to install Ray."""
    try:
        import ray
    except ImportError as error:
        raise RayUnavailable(f"{feature} needs Ray, which is not installed; {INSTALL_HINT}.") from error
    return ray


def connect(address: str | None, feature: str) -> ModuleType:
    """Join the Ray cluster at ``address`` (``None``: Ray's own choice, see ``ray.init``; ``"local"``: a
    new instance on this machine) unless this process already is in one, which is then used as it is.

    The driver's ``PYTHONPATH`` travels to the workers, so a checkout run from its source tree (not
    installed) runs the same code on every node that shares the checkout's filesystem.
    """
    ray = import_ray(feature)
    if ray.is_initialized():
        return ray
    check_address(address, feature)
    path = os.environ.get("PYTHONPATH")
    runtime_env = {"env_vars": {"PYTHONPATH": path}} if path else None
    # A new instance's raylet reaps what its workers started (the trainers of `cogail reproduce`), so a
    # trial stopped or killed never leaves its subprocess running; `ray start` takes the same flag as
    # RAY_kill_child_processes_on_worker_exit_with_raylet_subreaper=true.
    system_config = {SUBREAPER: True} if address == "local" else None
    try:
        ray.init(address=address, runtime_env=runtime_env, log_to_driver=False, _system_config=system_config)
    except (ConnectionError, ValueError) as error:
        raise _unreachable(address, feature, error) from error
    return ray


def check_address(address: str | None, feature: str) -> None:
    """``RayUnavailable`` for an address that is not host:port, or that nothing answers at: Ray itself keeps
    trying for minutes."""
    if address in (None, "auto", "local"):
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise RayUnavailable(f"{feature}: {address!r} is not a Ray cluster address; give host:port.")
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as error:
        raise _unreachable(address, feature, error) from error


def _unreachable(address: str | None, feature: str, error: Exception) -> RayUnavailable:
    return RayUnavailable(
        f"{feature} could not join a Ray cluster at {address!r} ({error}). Start one with `ray start "
        "--head` and pass the address it prints (host:port), or leave the address out to run on a local "
        "Ray instance."
    )


@contextmanager
def session(address: str | None, feature: str) -> Iterator[ModuleType]:
    """``connect``, and Ray shut down at the end of the block if it was started here."""
    ray = import_ray(feature)
    started = not ray.is_initialized()
    connect(address, feature)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()
