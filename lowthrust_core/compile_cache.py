"""
On-disk cache of compiled heyoka integrators and functions, shared by a user's processes.

Each process compiles the extremal systems it needs (`integrators`): 0.1 to 1 s a system
(tens of seconds with the whole sky), paid again by every `lowthrust solve`, sweep worker
and node. heyoka pickles an integrator with its compiled object code; loading it skips the
decomposition, code generation and optimisation, but deserialises the equations and
their decomposition: it costs 0.5 (the J2 constant-thrust variational system) to 0.8 (the
Keplerian seed cases' systems) of the compile (docs/benchmarks.md, start-up).
`taylor_adaptive` and `cfunc` are heyoka's constructors with this cache in front:

- Key: the SHA-256 of everything the compiled code depends on: the equations (or the
  outputs and variables), pickled by heyoka node for node and bit for bit (a variational
  system: its original equations, arguments and order); the events; every option
  (tolerance, compact mode ...) and the number of runtime parameters;
  heyoka's version and build (the path, size and time of its compiled module); Python's
  version; the CPU (`/proc/cpuinfo`: model and flags, or the platform's processor name).
- Folder (`folder`): `$LOWTHRUST_CACHE_DIR`, else `$XDG_CACHE_HOME/lowthrust`, else
  `~/.cache/lowthrust`; an empty `LOWTHRUST_CACHE_DIR` turns the cache off. One file per
  key, `KEY.heyoka` (the zlib-compressed pickle of the key and the object, 0.03 to 1.1 MB a
  system); any of them may be deleted at any time. Loading a pickle runs the code it names:
  the folder must be the user's own, as ~/.cache is.
- Safety: a file is written under a temporary name in the folder and renamed over its key
  (`atomic.open_atomic`), so concurrent processes read a whole file or none (two that miss
  together both compile and the last rename wins, with the same content). A file that does
  not decompress, does not unpickle, or names another key, is ignored and written again; a
  folder that cannot be written costs only the compile. An object is stored as heyoka
  built it, before any use, and a hit gets the initial state and parameters of its request,
  so results are bit-identical with and without the cache (test/test_compile_cache.py).
  An object built from what the key cannot render exactly (an event's callback without a
  `cache_key` naming what it does, a Python object; a type not known here) is built and not
  cached.
"""

import functools
import hashlib
import os
import pathlib
import pickle
import sys
import zlib

import heyoka as hy

from . import atomic

ENVIRONMENT = 'LOWTHRUST_CACHE_DIR'
"""Environment variable naming the cache folder (empty: no cache)."""
FORMAT = 1
"""Version of the file layout and of the key's description; a change starts a new cache."""
PICKLE_PROTOCOL = 4
"""Pickle protocol of the keys and files (fixed, so that a key does not change with it)."""
SUFFIX = '.heyoka'
"""Ending of the cache files' names."""
COMPRESSION_LEVEL = 1
"""zlib level of the files: 1 shrinks a pickle about 5 times (object code, IR) in 0.06 s
a 4.6 MB system, decompressed in 0.02 s; higher levels gain 20 % for twice the time."""
UNPICKLABLE = (pickle.PicklingError, AttributeError, TypeError, ValueError, RuntimeError)
"""What pickling an object that cannot be pickled raises (heyoka's C++ errors included)."""
CPU_FIELDS = ('vendor_id', 'cpu family', 'model', 'model name', 'stepping', 'flags')
"""Fields of /proc/cpuinfo (of its first processor) in the key: what LLVM targets."""


def folder():
    """Return where the cache lives (a pathlib.Path), or None when it is off."""
    configured = os.environ.get(ENVIRONMENT)
    if configured is not None:
        return pathlib.Path(configured).expanduser() if configured else None
    base = os.environ.get('XDG_CACHE_HOME', '')
    if not os.path.isabs(base):  # the XDG specification: a relative value is ignored
        base = os.path.join(os.path.expanduser('~'), '.cache')
    return pathlib.Path(base) / 'lowthrust'


def _cpu():
    machine = os.uname().machine
    try:
        with open('/proc/cpuinfo', encoding='utf-8', errors='replace') as stream:
            first = stream.read().split('\n\n')[0]
    except OSError:
        import platform  # 6 ms to import: only where /proc/cpuinfo is missing
        return (machine, platform.processor())
    fields = dict(line.split(':', 1) for line in first.splitlines() if ':' in line)
    fields = {name.strip(): value.strip() for name, value in fields.items()}
    return (machine,) + tuple(fields.get(name, '') for name in CPU_FIELDS)


@functools.lru_cache(maxsize=None)
def machine():
    """Describe what compiled code depends on besides its system: heyoka, Python, the CPU."""
    core = os.path.realpath(hy._core.__file__)
    status = os.stat(core)
    return (hy.__version__, core, status.st_size, status.st_mtime_ns,
            sys.version_info[:3], _cpu())


def key(kind, description):
    """Return the hex SHA-256 key of a compiled object of `kind` built from `description`."""
    exact = pickle.dumps((FORMAT, kind, description, machine()), protocol=PICKLE_PROTOCOL)
    return hashlib.sha256(exact).hexdigest()


def _load(path, expected):
    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        stored, value = pickle.loads(zlib.decompress(data))
    except Exception:  # noqa: B902 - a damaged or foreign file is rebuilt, whatever it held
        return None
    return value if stored == expected else None


def _store(path, name, value):
    try:
        data = zlib.compress(pickle.dumps((name, value), protocol=PICKLE_PROTOCOL),
                             COMPRESSION_LEVEL)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic.open_atomic(path, 'wb') as stream:
            stream.write(data)
    except (OSError, *UNPICKLABLE):
        # The cache is only an optimisation: what it cannot store is built again next time.
        pass


def cached(kind, description, build):
    """
    Return the object of `kind` built from `description`: from the cache, else `build()`.

    A built object is stored before it is returned (the caller has not used it yet).
    """
    where = folder()
    if where is None:
        return build()
    try:
        name = key(kind, description)
    except UNPICKLABLE:  # an expression heyoka cannot pickle: compiled, not cached
        return build()
    path = where / (name + SUFFIX)
    value = _load(path, name)
    if value is None:
        value = build()
        _store(path, name, value)
    return value


class Unkeyable(TypeError):
    """An argument the key cannot hold exactly (a callback, a type not known here)."""


def _exact(value):
    """
    Return an argument of a heyoka constructor in a form whose pickle is exact.

    Expressions stay heyoka's objects, whose pickle holds every node and number bit for bit
    (their printed form is cut after about 1000 characters, and prints the time and a
    variable named t alike). A variational system is its original equations, its
    arguments and its order, from which heyoka derives the rest.
    """
    if isinstance(value, hy.var_ode_sys):
        return ('var_ode_sys', _exact(value.sys[:value.n_orig_sv]), _exact(value.vargs),
                value.order)
    if isinstance(value, hy.t_event_dbl) and value.callback is None:
        return ('t_event', value.expression, str(value.direction), value.cooldown)
    if isinstance(value, hy.t_event_dbl) and hasattr(value.callback, 'cache_key'):
        return ('t_event', value.expression, str(value.direction), value.cooldown,
                value.callback.cache_key)  # a callback that a fixed key stands for
    if isinstance(value, (list, tuple)):
        return [_exact(item) for item in value]
    if isinstance(value, (hy.expression, bool, int, float, str)) or value is None:
        return value
    raise Unkeyable(f'compile_cache cannot key a {type(value).__name__}')


def _options(options):
    return sorted((name, len(value) if name == 'pars' else _exact(value))
                  for name, value in options.items())


def taylor_adaptive(system, state, **options):
    """
    Build or load heyoka's adaptive Taylor integrator of `system` through the cache.

    The arguments are those of heyoka's constructor (`hy.taylor_adaptive`). The key holds
    the system, the options and the number of runtime parameters (`pars`); a hit is given
    `state` (the seeds of the variations are heyoka's, which do not depend on it), `pars`
    and `time` (default 0) as a new integrator has them.
    """
    def build():
        return hy.taylor_adaptive(system, state, **options)
    try:
        description = (_exact(system), _options(options))
    except Unkeyable:
        return build()
    integrator = cached('taylor_adaptive', description, build)
    integrator.time = options.get('time', 0.0)
    integrator.state[:len(state)] = state  # a variational system keeps heyoka's seeds
    values = list(options.get('pars', ()))
    integrator.pars[:] = values + [0.0] * (len(integrator.pars) - len(values))
    return integrator


def cfunc(outputs, **options):
    """Build or load heyoka's compiled function of `outputs` (key: them, `vars`, options)."""
    def build():
        return hy.cfunc(outputs, **options)
    try:
        description = (_exact(list(outputs)), _options(options))
    except Unkeyable:
        return build()
    return cached('cfunc', description, build)
