"""A warm start for the stage processes: ``python -m pipeline.stages.<name>`` hands itself to a server process that
already has the libraries imported, which forks a copy of itself to run the stage.

Every stage is its own Python process (DVC runs ``python -m pipeline.stages.…``), and before it does any work it
imports numpy, polars, pyarrow, numba and, for the GNG / HMM / filter stages, scikit-learn, scipy.stats, hmmlearn,
filterpy and matplotlib: 0.5–1.9 s of the 1–6 s each flight-side stage takes in a drop-in (issue 25). Here the
first stage process that finds no server starts one in the background (its own session, no terminal, stdio on
``/dev/null``) and runs itself as usual. The server listens on a Unix socket at once and imports the libraries and
the stage modules' imports step by step (:data:`PRELOAD`, the early flight-side stages' needs first), looking for
requests between steps. A later stage process connects, passes its standard streams (the descriptors themselves),
working directory, arguments and environment, and the server forks: the child takes them over and runs the stage
module as ``__main__`` exactly as ``python -m`` would (whatever was not imported yet it imports itself), its exit
status goes back to the waiting process, which exits with it (signals it receives are passed on to the child). The
server exits after :data:`IDLE_S` seconds without a request.

The same bytes either way: a child is a copy of a process that imported the same modules from the same files in the
same environment and ran nothing else — no stage code, no kernel of the package (one trivial kernel is compiled to
bring numba's JIT up; the server starts no threads, numba's pools are made in the child, as in a fresh process).
The server is keyed by this interpreter, the package's directory, a stamp of every package source file (mtime and
size, as :mod:`pipeline.kernel_cache`) and the environment except DVC's per-stage variables: any edit of the code,
another checkout or another environment (the e2e test's ``NPY_DISABLE_CPU_FEATURES``) gets its own server, and an
outdated one is never asked. The e2e test runs the smoke graph with ``FLYINF_WARM=0`` (every stage cold) and warm,
and compares every output of the lock.

Off with ``FLYINF_WARM=0``. Only the exact form ``python -m pipeline.stages.<name> [args]`` is handed over
(interpreter options such as ``-X importtime`` or ``-m cProfile`` run cold, as written). Linux only (descriptor
passing and ``os.pidfd_open``); elsewhere every stage runs cold."""
from __future__ import annotations

import atexit
import hashlib
import importlib
import json
import os
import runpy
import select
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

__all__ = ["ENV_OFF", "IDLE_S", "hand_over", "server_key", "socket_path", "run_on_server", "stop_server",
           "NoServer", "serve"]

ENV_OFF = "FLYINF_WARM"          # "0": no warm start
ENV_DIR = "FLYINF_WARM_DIR"      # where the sockets live (tests: a temporary directory)
IDLE_S = 300.0                   # a server exits after this long without a request
# set by DVC for each stage, or by the shell: not part of what a process imports
VOLATILE = frozenset({"DVC_ROOT", "DVC_STAGE", "PWD", "OLDPWD", "SHLVL", "_", "COLUMNS", "LINES",
                      "PYTEST_CURRENT_TEST"})
# what the server imports, in this order, one step between requests: the early flight-side stages' needs first (a
# stage arriving meanwhile is forked with what is there and imports the rest itself); "stage:x" is a stage module's
# imports, "jit" brings numba's JIT up; a missing optional library is skipped
PRELOAD = ("numpy", "pyarrow", "pyarrow.parquet", "pyarrow.compute", "polars", "numba", "stage:ingest",
           "stage:features", "jit", "sklearn.base", "sklearn.cluster", "stage:gng", "hmmlearn.hmm",
           "matplotlib.figure", "matplotlib.backends.backend_agg", "matplotlib.patches", "stage:belief_correction",
           "filterpy.kalman", "stage:success_rate", "stage:report", "scipy.spatial", "joblib", "stage:*")
NOT_STAGES = frozenset({"warm", "profile", "common", "dvcfile"})
PACKAGE = Path(__file__).resolve().parents[1]      # .../pipeline
_HDR = struct.Struct("!Q")
_IN_CHILD = False                                  # set in a server's child: never hand over again
_SERVER_FDS: list = []                             # the server's own files, closed in each child
_INT = struct.Struct("!q")


class NoServer(Exception):
    """No warm server answers for this key."""


def stage_argv(orig_argv: list[str] | None = None) -> list[str] | None:
    """``["gng", "real"]`` for ``python -m pipeline.stages.gng real``; None for any other command line (options
    before ``-m``, another module, the server itself)."""
    argv = list(sys.orig_argv if orig_argv is None else orig_argv)
    if len(argv) < 3 or argv[1] != "-m" or not argv[2].startswith("pipeline.stages."):
        return None
    name = argv[2][len("pipeline.stages."):]
    if not name.isidentifier() or name in NOT_STAGES:
        return None
    return [name, *argv[3:]]


def server_key(environ: dict[str, str] | None = None) -> str:
    """What a server must share with a stage process to run it: the interpreter, the package directory, its sources'
    stamp, the installed libraries (the modification time of each ``sys.path`` directory of the interpreter's
    prefix) and the environment (without :data:`VOLATILE`)."""
    from pipeline.kernel_cache import sources_digest

    env = os.environ if environ is None else environ
    h = hashlib.sha1()
    h.update(f"{sys.executable}\0{sys.version}\0{PACKAGE}\0{sources_digest(PACKAGE)}\0".encode())
    # the installed libraries: a pip install, upgrade or removal changes its site-packages directory's listing
    for d in sys.path:
        if d and os.path.isabs(d) and any(d.startswith(os.path.join(pre, "")) for pre in {sys.prefix,
                                                                                          sys.base_prefix}):
            try:
                h.update(f"{d}\0{os.stat(d).st_mtime_ns}\0".encode())
            except OSError:
                pass
    for k in sorted(env):
        if k not in VOLATILE and k != ENV_DIR:
            h.update(f"{k}={env[k]}\0".encode())
    return h.hexdigest()[:20]


def socket_dir(environ: dict[str, str] | None = None) -> Path:
    """``$FLYINF_WARM_DIR``, else ``flyinf-warm-<uid>`` in ``$XDG_RUNTIME_DIR`` or the temporary directory."""
    env = os.environ if environ is None else environ
    base = env.get(ENV_DIR) or os.path.join(env.get("XDG_RUNTIME_DIR") or tempfile.gettempdir(),
                                            f"flyinf-warm-{os.getuid()}")
    return Path(base)


def socket_path(key: str, environ: dict[str, str] | None = None) -> Path:
    return socket_dir(environ) / f"{key}.sock"


def hand_over() -> None:
    """Called when :mod:`pipeline.stages` is imported: in a process started as ``python -m pipeline.stages.<name>``,
    run the stage on the warm server and exit with its status; with no server, start one and return (the stage
    then runs here, cold)."""
    if (_IN_CHILD or os.environ.get(ENV_OFF, "1") == "0" or not hasattr(socket, "send_fds")
            or not hasattr(os, "pidfd_open")):
        return
    argv = stage_argv()
    if argv is None:
        return
    key = server_key()
    try:
        code = run_on_server(key, argv)
    except NoServer:
        _start_server(key)
        return
    if code < 0:                                   # the child died of a signal: so do we
        signal.signal(-code, signal.SIG_DFL)
        os.kill(os.getpid(), -code)
    os._exit(code & 0xFF)


def run_on_server(key: str, argv: list[str]) -> int:
    """Run ``python -m pipeline.stages.<argv[0]> argv[1:]`` on the server for ``key`` with this process's standard
    streams, directory and environment; returns its exit code (negative: the signal that ended it). Raises
    :class:`NoServer` when nothing listens."""
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect(str(socket_path(key)))
    except OSError as e:
        s.close()
        raise NoServer(str(e)) from None
    with s:
        req = json.dumps({"argv": argv, "cwd": os.getcwd(), "env": dict(os.environ),
                          "orig_argv": list(sys.orig_argv)}).encode()
        try:
            socket.send_fds(s, [_HDR.pack(len(req))], [0, 1, 2])
            s.sendall(req)
            pid = _INT.unpack(_recv_exact(s, _INT.size))[0]
        except (OSError, EOFError) as e:           # the server went away before it forked: run cold
            raise NoServer(str(e)) from None
        forward = {sig: signal.signal(sig, lambda n, _f: os.kill(pid, n))
                   for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)}
        try:
            status = _INT.unpack(_recv_exact(s, _INT.size))[0]
        except (OSError, EOFError):                # lost the server mid-run: report a failure
            status = 70                            # EX_SOFTWARE
        finally:
            for sig, old in forward.items():
                signal.signal(sig, old)
        return status


def _recv_exact(s: socket.socket, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = s.recv(n - len(buf))
        if not chunk:
            raise EOFError("connection closed")
        buf += chunk
    return bytes(buf)


def _start_server(key: str) -> None:
    """Start the server for ``key`` in the background (its own session; stdio on /dev/null, errors in
    ``<key>.log``). Failing to start one is not an error: every stage then runs cold."""
    d = socket_dir()
    try:
        d.mkdir(mode=0o700, parents=True, exist_ok=True)
        env = {k: v for k, v in os.environ.items() if k not in ("DVC_STAGE",)}
        with open(d / f"{key}.log", "ab") as log:
            subprocess.Popen([sys.executable, "-c", f"from pipeline.stages.warm import serve; serve({key!r})"],
                             cwd=PACKAGE.parent,
                             env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log,
                             start_new_session=True, close_fds=True)
    except OSError:
        pass


def stop_server(key: str, environ: dict[str, str] | None = None) -> bool:
    """Ask the server for ``key`` to exit (tests, benchmarks measuring a cold start); whether one answered."""
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect(str(socket_path(key, environ)))
        with s:
            socket.send_fds(s, [_HDR.pack(0)], [])
            s.recv(1)
        return True
    except OSError:
        return False
    finally:
        s.close()


# --- the server -----------------------------------------------------------------------------------------------

def serve(key: str, idle_s: float = IDLE_S) -> None:
    """Import, listen on the socket for ``key``, fork a child per request; return after ``idle_s`` without one."""
    import fcntl

    d = socket_dir()
    d.mkdir(mode=0o700, parents=True, exist_ok=True)
    lock = open(d / f"{key}.lock", "w")
    _SERVER_FDS.append(lock)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return                                     # another server for this key is starting or running
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))   # SIGTERM: remove the socket on the way out
    from pipeline.dispatch import pin_cpu_dispatch

    pin_cpu_dispatch()                             # as every stage process does before numpy
    path = socket_path(key)
    tmp = d / f".{key}.{os.getpid()}.sock"
    lst = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    lst.bind(str(tmp))
    lst.listen(16)
    _SERVER_FDS.append(lst)
    os.replace(tmp, path)                          # clients see the socket once it listens
    _compile_kernels()
    pending = _preload_steps()
    running: dict[int, tuple[socket.socket, int]] = {}   # pidfd -> (connection, pid)
    last = time.monotonic()
    try:
        while True:
            wait = [lst, *(c for c, _ in running.values() if c is not None)]
            ready, _, _ = select.select(wait + list(running), [], [], 0.0 if pending else 5.0)
            if not ready and pending:
                pending.pop(0)()                   # one import step, then look for requests again
                continue
            if not ready and not running and (time.monotonic() - last > idle_s or not PACKAGE.is_dir()):
                return                             # idle, or the checkout is gone
            for r in ready:
                if r is lst:
                    conn, _ = lst.accept()
                    last = time.monotonic()
                    if not _accept(conn, lst, running):
                        return                     # asked to stop
                elif isinstance(r, int):           # a child exited
                    conn, pid = running.pop(r)
                    os.close(r)
                    _, st = os.waitpid(pid, 0)
                    if conn is not None:
                        try:
                            conn.sendall(_INT.pack(os.waitstatus_to_exitcode(st)))
                        except OSError:
                            pass
                        conn.close()
                    last = time.monotonic()
                else:                              # the stage process went away (killed): end its child
                    for fd, (c, pid) in list(running.items()):
                        if c is r:
                            try:
                                os.kill(pid, signal.SIGTERM)
                            except OSError:
                                pass
                            c.close()
                            running[fd] = (None, pid)
                            break
    finally:
        lst.close()
        for f in (path, d / f"{key}.lock", d / f"{key}.log"):
            try:
                if f.suffix != ".log" or f.stat().st_size == 0:   # an error log is kept for the user
                    f.unlink()
            except OSError:
                pass


def _preload_steps() -> list:
    """The import steps of :data:`PRELOAD` as callables."""
    done: set[str] = set()

    def stage(name: str) -> None:                  # the stage module's imports; each child runs the module afresh
        try:
            importlib.import_module(f"pipeline.stages.{name}")
        except Exception:                          # noqa: BLE001 - a broken stage fails in its own child, as cold
            pass
        _forget(f"pipeline.stages.{name}")

    def module(name: str) -> None:
        try:
            importlib.import_module(name)
        except ImportError:
            pass

    steps = []
    for item in PRELOAD:
        if item == "jit":
            steps.append(_start_jit)
        elif item == "stage:*":
            rest = sorted(f.stem for f in (PACKAGE / "stages").glob("*.py") if not f.stem.startswith("_")
                          and f.stem not in NOT_STAGES and f.stem not in done)
            steps += [lambda n=n: stage(n) for n in rest]
        elif item.startswith("stage:"):
            done.add(item[6:])
            steps.append(lambda n=item[6:]: stage(n))
        else:
            steps.append(lambda n=item: module(n))
    return steps


def _start_jit() -> None:
    """Compile one trivial kernel (not cached, not parallel: no threads): numba's code generator and LLVM's JIT
    come up here, once, instead of in each child's first kernel load (≈ 0.37 s a stage)."""
    import numba
    import numpy as np

    @numba.njit(nogil=True)
    def _one(x):
        return x + 1.0

    _one(np.zeros(1))


def _compile_kernels() -> None:
    """Compile, in a process of its own (a parallel kernel may start threads, and the server must not), the numba
    kernels a run may not have compiled yet: the resampler's interpolation, needed only by a log whose stamps are
    off the grid (the synthetic pilots' logs are on it), which would otherwise compile (≈ 1.3 s) during the first
    real log's ingest. They land in numba's on-disk cache; cached ones just load."""
    try:
        subprocess.Popen([sys.executable, "-c", "from pipeline.flightlogs._resample import compile_kernels; "
                          "compile_kernels()"], cwd=PACKAGE.parent, stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, close_fds=True,
                         preexec_fn=lambda: os.nice(10))
    except OSError:
        pass


def _forget(module: str) -> None:
    sys.modules.pop(module, None)
    parent, _, attr = module.rpartition(".")
    if parent in sys.modules and hasattr(sys.modules[parent], attr):
        delattr(sys.modules[parent], attr)


def _accept(conn: socket.socket, lst: socket.socket, running: dict) -> bool:
    """Read one request and fork its child; False for a stop request."""
    try:
        msg, fds, _, _ = socket.recv_fds(conn, _HDR.size, 3)
        if len(msg) < _HDR.size:
            raise EOFError
        n = _HDR.unpack(msg)[0]
        if n == 0:
            conn.close()
            return False
        if len(fds) != 3:
            raise EOFError
        req = json.loads(_recv_exact(conn, n))
    except (OSError, EOFError, ValueError):
        conn.close()
        return True
    pid = os.fork()
    if pid == 0:
        _child(req, fds, [c for c, _ in running.values() if c is not None], list(running), conn)
    for fd in fds:
        os.close(fd)
    try:
        conn.sendall(_INT.pack(pid))
        pidfd = os.pidfd_open(pid)
    except OSError:
        conn.close()
        return True
    running[pidfd] = (conn, pid)
    return True


def _child(req: dict, fds: list[int], socks: list[socket.socket], pidfds: list[int], conn: socket.socket) -> None:
    """In the forked child: become ``python -m pipeline.stages.<name> args`` in the caller's streams, directory
    and environment; never returns."""
    global _IN_CHILD
    _IN_CHILD = True
    code = 1
    try:
        for s in [*socks, *_SERVER_FDS]:
            s.close()
        for fd in pidfds:
            os.close(fd)
        conn.close()
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGCHLD, signal.SIGPIPE):
            signal.signal(sig, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGPIPE, signal.SIG_IGN)   # as Python sets it up
        for i, fd in enumerate(fds):
            os.dup2(fd, i)
            os.close(fd)
        os.chdir(req["cwd"])
        os.environ.clear()
        os.environ.update(req["env"])
        sys.orig_argv = req["orig_argv"]
        name, *args = req["argv"]
        sys.argv = [f"pipeline.stages.{name}", *args]
        sys.path[0] = req["cwd"]
        for stream, tty_line in ((sys.stdout, os.isatty(1)), (sys.stderr, True)):
            stream.reconfigure(line_buffering=tty_line)
        try:
            runpy.run_module(f"pipeline.stages.{name}", run_name="__main__", alter_sys=True)
            code = 0
        except SystemExit as e:
            code = _exit_code(e.code)
        except KeyboardInterrupt:
            traceback.print_exc()
            code = -signal.SIGINT
        except BaseException:                      # noqa: BLE001 - as the interpreter reports an uncaught error
            traceback.print_exc()
            code = 1
        try:                                       # as the interpreter ends: join non-daemon threads, then atexit
            threading._shutdown()
        except Exception:                          # noqa: BLE001
            pass
        atexit._run_exitfuncs()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except Exception:                          # noqa: BLE001
            pass
        if code < 0:
            signal.signal(-code, signal.SIG_DFL)
            os.kill(os.getpid(), -code)
        os._exit(code & 0xFF)


def _exit_code(c) -> int:
    if c is None:
        return 0
    if isinstance(c, int):
        return c
    print(c, file=sys.stderr)
    return 1


