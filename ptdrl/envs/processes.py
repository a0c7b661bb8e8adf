"""Which processes may build the simulator: not a ``fork`` child of a process that ran torch.

A child forked after torch has started its OpenMP thread pool hangs at its first parallel kernel
(the pool's threads are not copied by ``fork``): TorchRL's ``ParallelEnv`` with
``mp_start_method="fork"`` never returns from its workers' first reset. ``spawn`` (TorchRL's
default unless the program set another start method) and ``forkserver`` start fresh interpreters
and work. Rather than hang, the builders refuse a forked child at once (``check_process``).
"""

from __future__ import annotations

import os

# The pid of the process that imported this module: a forked child inherits the module and so
# this value, a spawned one imports it afresh.
_IMPORT_PID = os.getpid()


def check_process(what: str) -> None:
    """Raise if this is a forked child of the process that imported ``ptdrl`` (see the module)."""
    if os.getpid() != _IMPORT_PID:
        raise RuntimeError(
            f"{what} in a process forked from one that already ran torch (pid {_IMPORT_PID}): "
            "its OpenMP thread pool is not copied by fork, and the first parallel kernel hangs. "
            "Start workers with 'spawn' (TorchRL's ParallelEnv default: leave mp_start_method "
            "unset, or pass mp_start_method='spawn'; multiprocessing.get_context('spawn'))"
        )
