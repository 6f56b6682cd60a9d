"""A sweep over several processes (one per host, or one per GPU): JAX's own multi-process runtime.

    # two hosts, one process each; host-a runs process 0, which serves the coordinator
    host-a$ python train.py sweep --grid G --coordinator host-a:9876 --num-processes 2 --process-id 0
    host-b$ python train.py sweep --grid G --coordinator host-a:9876 --num-processes 2 --process-id 1
    # SLURM, Open MPI, Kubernetes: JAX reads the three from the job's environment
    srun python train.py sweep --grid G --distributed

What the processes agree on goes through the coordinator's key-value store and barriers, each with
a timeout that names a process that is gone (``ProcessLost``), so none waits forever
(docs/ARCHITECTURE.md, "In several processes"). Between segments a barrier waits
``--barrier-timeout``; the ``patient`` points (start-up, the plan, the restore, a batch's first
segment, the report) at least ``STARTUP_TIMEOUT``, since compile times differ between hosts. After
a ``ProcessLost`` the runtime cannot shut down cleanly, so the command leaves at once (``leave``).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import re
import socket
import sys
import time
from typing import Any

CONNECT_TIMEOUT = 120  # s a process waits for the coordinator (and JAX for every process to join)
BARRIER_TIMEOUT = 3600  # s a process waits at a barrier for the others (the skew of a segment between hosts)
# s at least at the points before the first segment and after the last (compiles, restores, report)
STARTUP_TIMEOUT = 1800
HEARTBEAT_TIMEOUT = 100  # s of silence after which JAX's coordination service declares a process dead (JAX's default)
EXIT_LOST = 3  # the exit status after another process was lost


class DistributedError(RuntimeError):
    """A multi-process sweep that cannot start or go on: no coordinator, processes that disagree."""


class ProcessLost(DistributedError):
    """Another process did not reach a point every process must reach, within the timeout."""

    def __init__(self, message: str, missing: list[int]):
        super().__init__(message)
        self.missing = missing


@dataclasses.dataclass(frozen=True)
class Cluster:
    """How this process joins the others; None fields are read from the cluster's environment."""
    coordinator: str | None = None  # host:port of process 0
    num_processes: int | None = None
    process_id: int | None = None
    connect_timeout: float = CONNECT_TIMEOUT
    barrier_timeout: float = BARRIER_TIMEOUT
    heartbeat_timeout: int = HEARTBEAT_TIMEOUT


_state = {"barrier_timeout": float(BARRIER_TIMEOUT)}
_names = itertools.count()  # every process makes the same calls in the same order: equal names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command-line flags of a multi-process sweep (``train.py sweep``)."""
    g = parser.add_argument_group("several processes (hosts or GPUs): JAX's multi-process runtime")
    g.add_argument("--distributed", action="store_true",
                   help="join a multi-process sweep; what the three flags below do not give is read from the "
                        "cluster's environment as JAX detects it (SLURM, Open MPI, Kubernetes)")
    g.add_argument("--coordinator", metavar="HOST:PORT", default=None,
                   help="process 0's address and a free port (process 0 serves the coordinator there); "
                        "implies --distributed")
    g.add_argument("--num-processes", type=int, default=None,
                   help="how many processes run the sweep; implies --distributed")
    g.add_argument("--process-id", type=int, default=None,
                   help="this process's number, 0 .. N-1; implies --distributed")
    g.add_argument("--connect-timeout", type=float, default=CONNECT_TIMEOUT,
                   help="seconds to wait for the coordinator and for every process to join")
    g.add_argument("--barrier-timeout", type=float, default=BARRIER_TIMEOUT,
                   help="seconds a process waits for the others after each segment before it stops, naming the "
                        f"missing ones (before the first segment and after the last: at least {STARTUP_TIMEOUT} s)")
    g.add_argument("--heartbeat-timeout", type=int, default=HEARTBEAT_TIMEOUT,
                   help="seconds without a heartbeat after which JAX declares a process dead and stops the others")


def from_args(args: argparse.Namespace) -> Cluster | None:
    """The ``Cluster`` the flags ask for; None for a sweep in this process alone."""
    if not (args.distributed or args.coordinator or args.num_processes is not None or args.process_id is not None):
        return None
    return Cluster(args.coordinator, args.num_processes, args.process_id, args.connect_timeout, args.barrier_timeout,
                   args.heartbeat_timeout)


def _detected(cluster: Cluster) -> tuple[str | None, int | None, int | None]:
    """The coordinator, process count and id, those not given read from the environment (SLURM,
    Open MPI, Kubernetes) by JAX's own cluster detection; None where neither gives one."""
    given = (cluster.coordinator, cluster.num_processes, cluster.process_id)
    if None not in given:
        return given
    try:
        from jax._src import clusters  # what jax.distributed.initialize() itself calls

        found = clusters.ClusterEnv.auto_detect_unset_distributed_params(*given, None, None,
                                                                         int(cluster.connect_timeout))
        return found[0], found[1], found[2]
    except Exception:  # noqa: BLE001  (detection is best effort: JAX's own initialize then fails with its reason)
        return given


def _split(address: str) -> tuple[str, int]:
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise DistributedError(f"--coordinator {address!r}: expected HOST:PORT, e.g. node01:9876")
    return host.strip("[]"), int(port)


def _wait_for_coordinator(address: str, timeout: float, who: str) -> None:
    host, port = _split(address)
    deadline, reason = time.monotonic() + timeout, "no answer"
    while True:
        try:
            with socket.create_connection((host, port), timeout=max(0.1, min(5.0, deadline - time.monotonic()))):
                return
        except OSError as e:
            reason = e.strerror or type(e).__name__
        if time.monotonic() >= deadline:
            raise DistributedError(
                f"{who}: cannot reach the coordinator at {address} within {timeout:g} s ({reason}); process 0 serves "
                f"it: start process 0 with --coordinator {address}, check the host name and port, and that the port "
                f"is open between the hosts (--connect-timeout waits longer)")
        time.sleep(0.2)


def _check_port_free(address: str, who: str) -> None:
    _, port = _split(address)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("", port))
        except OSError as e:
            raise DistributedError(f"{who}: cannot serve the coordinator on port {port} ({e.strerror}); "
                                   f"another program holds it: choose another port in --coordinator") from None


def initialize(cluster: Cluster, log=None) -> tuple[int, int]:
    """Joins this process to the others (``jax.distributed.initialize``), before JAX starts a
    backend; returns (process id, process count)."""
    import jax
    from jax._src import distributed as jax_distributed
    from jax._src import xla_bridge

    if jax_distributed.global_state.client is not None:  # joined already (a second sweep of one command)
        return jax.process_index(), jax.process_count()
    address, n, pid = _detected(cluster)
    missing = [flag for flag, v in (("--coordinator", address), ("--num-processes", n), ("--process-id", pid))
               if v is None]
    if missing:
        raise DistributedError(f"a multi-process sweep needs {', '.join(missing)}: no cluster environment "
                               "(SLURM, Open MPI, Kubernetes) gave them")
    if n < 1 or not 0 <= pid < n:
        raise DistributedError(f"--process-id {pid} with --num-processes {n}: the ids are 0 .. {n - 1}")
    who = f"process {pid} of {n}"
    if pid == 0:
        _check_port_free(address, who)
    else:
        _wait_for_coordinator(address, cluster.connect_timeout, who)
    if xla_bridge.backends_are_initialized():
        raise DistributedError("a process must join the others before JAX starts (jax.distributed.initialize "
                               "comes first); call distributed.initialize before anything that uses JAX")
    if jax.config.jax_cpu_collectives_implementation is None:  # CPU processes talk through gloo (TCP)
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    (log or _stderr)(f"{who}: joining the coordinator at {address} (every process has {cluster.connect_timeout:g} s "
                     "to join)")
    jax.distributed.initialize(address, n, pid, initialization_timeout=max(1, int(cluster.connect_timeout)),
                               heartbeat_timeout_seconds=max(1, int(cluster.heartbeat_timeout)))
    _state["barrier_timeout"] = float(cluster.barrier_timeout)
    return pid, n


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _client():
    from jax._src import distributed as jax_distributed

    return jax_distributed.global_state.client


def process_index() -> int:
    import jax

    return jax.process_index()


def process_count() -> int:
    import jax

    return jax.process_count()


def is_primary() -> bool:
    """Process 0: the one that writes the sweep's files (the others write only checkpoint shards)."""
    return process_index() == 0


def label() -> str:
    """``process i/N: `` before a line of a multi-process sweep; empty in one process (also before
    JAX has started: it starts nothing)."""
    if _client() is None:
        return ""
    return f"process {process_index()}/{process_count()}: " if process_count() > 1 else ""


def _name(what: str) -> str:
    return f"clfd_jax/{next(_names)}/{re.sub(r'[^A-Za-z0-9_.-]+', '_', what)}"


def _missing_from(error: BaseException) -> list[int]:
    """The process ids a coordination-service timeout names (``... timed out task names: 1``)."""
    text = str(error).split("timed out task names:", 1)[-1] if "timed out task names:" in str(error) else ""
    return sorted({int(x) for x in re.findall(r"(?:task:)?\b(\d+)\b", text.split("RPC:", 1)[0])})


def _lost(what: str, missing: list[int], timeout: float, error: BaseException | None = None) -> ProcessLost:
    n = process_count()
    names = ", ".join(map(str, missing)) if missing else "another process"
    detail = "" if missing or error is None else f" ({' '.join(str(error).split())[:300]})"
    return ProcessLost(
        f"process {process_index()} of {n}: process {names} did not reach {what} within {timeout:g} s{detail}: it "
        f"stopped, hangs or is that much slower; this process stops too. The sweep continues from its last "
        f"checkpoint when all {n} processes are started again with --resume (--barrier-timeout waits longer)",
        missing)


def _timeout(patient: bool) -> float:
    return max(_state["barrier_timeout"], STARTUP_TIMEOUT) if patient else _state["barrier_timeout"]


def sync(what: str, patient: bool = False) -> None:
    """A barrier of every process; ``ProcessLost`` naming those that did not arrive in time.
    Nothing in one process."""
    if process_count() == 1:
        return
    timeout = _timeout(patient)
    try:
        _client().wait_at_barrier(_name(what), int(timeout * 1000))
    except Exception as e:  # noqa: BLE001  (the runtime raises its own error type)
        raise _lost(what, _missing_from(e), timeout, e) from None


def exchange(what: str, text: str, patient: bool = True) -> list[str]:
    """Every process's ``text``, by process id (through the coordinator's key-value store)."""
    if process_count() == 1:
        return [text]
    timeout = _timeout(patient)
    client, key = _client(), _name(what)
    client.key_value_set(f"{key}/{process_index()}", text)
    deadline, out = time.monotonic() + timeout, []
    for p in range(process_count()):
        try:
            left = max(1, int((deadline - time.monotonic()) * 1000))
            out.append(client.blocking_key_value_get(f"{key}/{p}", left))
        except Exception as e:  # noqa: BLE001
            raise _lost(what, [p], timeout, e) from None
    return out


def agree(what: str, error: BaseException | None) -> None:
    """Every process goes on, or every process stops: raises ``error`` here, or a
    ``DistributedError`` that quotes another process's, when any process had one."""
    if process_count() == 1:
        if error is not None:
            raise error
        return
    texts = exchange(what, "" if error is None else f"{type(error).__name__}: {error}")
    if error is not None:
        raise error
    for p, text in enumerate(texts):
        if text:
            raise DistributedError(f"process {p} stopped at {what}, so this one stops too: {text}")


def allgather(tree: Any, mesh) -> Any:
    """A pytree of arrays sharded over ``mesh`` as numpy arrays, whole, on every process."""
    import jax
    import numpy as np
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    if process_count() == 1:
        return jax.device_get(tree)
    whole = jax.jit(lambda t: t, out_shardings=NamedSharding(mesh, P()))(tree)
    return jax.tree.map(lambda x: np.asarray(x.addressable_data(0)), whole)


def leave(code: int = EXIT_LOST) -> None:
    """Exits now, without JAX's shutdown, which would wait for the lost process."""
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


__all__ = ["Cluster", "DistributedError", "ProcessLost", "add_arguments", "from_args", "initialize", "sync",
           "exchange", "agree", "allgather", "is_primary", "label", "leave"]
