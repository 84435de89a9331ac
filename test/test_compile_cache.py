"""The on-disk cache of compiled integrators: same results, safe files, keys that change."""

import json
import os
import pathlib
import subprocess
import sys

import heyoka as hy
from lowthrust_core import compile_cache, dynamics, integrators
import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED_20 = str(ROOT / 'config/transfers/seed_om_20rev.yaml')


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """Point LOWTHRUST_CACHE_DIR at a fresh folder; return it."""
    folder = tmp_path / 'cache'
    monkeypatch.setenv(compile_cache.ENVIRONMENT, str(folder))
    return folder


class Builds:
    """Count heyoka's compiles (the cache's misses) while it is patched in."""

    def __init__(self, monkeypatch):
        self.count = 0
        for name in ('taylor_adaptive', 'cfunc'):
            monkeypatch.setattr(hy, name, self.counted(getattr(hy, name)))

    def counted(self, constructor):
        def build(*args, **kwargs):
            self.count += 1
            return constructor(*args, **kwargs)
        return build


def oscillator(omega=1.0, state=(1.0, 0.0), **options):
    """Build x'' = -omega^2 x + p0 through the cache (a small system: cheap to compile)."""
    x, v = hy.make_vars('x', 'v')
    options = {'tol': 1e-12, 'compact_mode': True, 'pars': [0.5], **options}
    return compile_cache.taylor_adaptive([(x, v), (v, -omega ** 2 * x + hy.par[0])],
                                         list(state), **options)


def files(folder):
    return sorted(path.name for path in folder.iterdir()) if folder.exists() else []


def regularised_extremal():
    """Build the constant-thrust extremal in s with its K = Kf event (the solver's)."""
    system, _, _, _, K, dt, _, _ = integrators._constant_thrust_system(
        'atan', True, 'hamiltonian', ())
    t = hy.make_vars('t')
    return compile_cache.taylor_adaptive(
        system + [(t, dt)], [1.0] + [0.0] * len(system), tol=1e-10, compact_mode=True,
        t_events=integrators._events(True, K))


def fly(integrator, pars):
    """Propagate a regularised extremal from an eccentric inclined orbit to K = Kf."""
    layout = integrators.constant_thrust_layout(True, quadrature=True)
    values = dict(zip(dynamics.STATE_NAMES, (1.0, 0.1, 0.0, 0.1, 0.0, 0.0)))
    values.update(m=1.0, l_m=-0.5, K=0.0, t=0.0,
                  **dict(zip(dynamics.COSTATE_NAMES, (0.4, 0.2, 0.1, 0.05, 0.02, 0.01))))
    integrators.reset(integrator, layout.initial_state(values), 0.0, pars)
    outcome = integrator.propagate_until(400.0)
    return outcome[0], integrator.time, np.array(integrator.state)


def test_a_cached_extremal_flies_bit_identically_to_a_compiled_one(cache, monkeypatch):
    # Constant thrust (w = 1) of 2e-3, eps 1e-2, to Kf = 4 pi: thrust arcs and coasts.
    pars = np.array([0.3, 1.0, 2e-3, 0.5, 1.0, 0.0, 1e-2, 0.0, 1e-6, 0.0, 4 * np.pi])
    monkeypatch.setenv(compile_cache.ENVIRONMENT, '')
    compiled = fly(regularised_extremal(), pars)  # the cache off
    monkeypatch.setenv(compile_cache.ENVIRONMENT, str(cache))
    stored = fly(regularised_extremal(), pars)  # compiled, then stored
    builds = Builds(monkeypatch)
    loaded = fly(regularised_extremal(), pars)
    assert builds.count == 0 and len(files(cache)) == 1  # loaded from the file
    assert compiled[0] == hy.taylor_outcome(-1)  # stopped by the K = Kf event
    for other in (stored, loaded):
        assert other[0] == compiled[0] and other[1] == compiled[1]
        assert np.array_equal(other[2], compiled[2])


def test_a_cached_function_evaluates_bit_identically(cache, monkeypatch):
    x, lam = dynamics.state_variables()
    accel = dynamics.power_limited_acceleration(x, lam, hy.time, hy.par[0])
    outputs = [hy.expression(a) for a in accel]
    first = compile_cache.cfunc(outputs, vars=list(x) + list(lam))
    builds = Builds(monkeypatch)
    second = compile_cache.cfunc(outputs, vars=list(x) + list(lam))
    assert builds.count == 0
    points = np.random.default_rng(7).uniform(0.1, 1.0, (12, 5))
    arguments = {'pars': np.full((1, 5), 0.7), 'time': np.linspace(0.0, 3.0, 5)}
    assert np.array_equal(first(points, **arguments), second(points, **arguments))


def test_a_hit_gets_the_state_and_parameters_of_its_request(cache, monkeypatch):
    oscillator().propagate_until(1.0)
    builds = Builds(monkeypatch)
    integrator = oscillator(state=(3.0, -2.0), pars=[0.25])
    assert builds.count == 0
    assert list(integrator.state) == [3.0, -2.0]
    assert list(integrator.pars) == [0.25] and integrator.time == 0.0


@pytest.mark.parametrize('damage', [b'', b'not a cache file', 'truncated', 'flipped'])
def test_a_damaged_file_is_ignored_and_written_again(cache, monkeypatch, damage):
    oscillator()
    (path,) = cache.iterdir()
    data = path.read_bytes()
    if damage == 'truncated':
        damage = data[:len(data) // 2]
    elif damage == 'flipped':
        damage = data[:100] + bytes([data[100] ^ 0xFF]) + data[101:]
    path.write_bytes(damage)
    builds = Builds(monkeypatch)
    integrator = oscillator()
    assert builds.count == 1
    integrator.propagate_until(1.0)
    assert np.isfinite(integrator.state).all()
    assert path.read_bytes() == data  # rebuilt and stored again (the same compile)
    oscillator()
    assert builds.count == 1


def test_a_file_under_another_key_is_not_used(cache, monkeypatch):
    oscillator(omega=1.0)
    (first,) = cache.iterdir()
    data = first.read_bytes()
    oscillator(omega=2.0)
    (second,) = [cache / name for name in files(cache) if name != first.name]
    second.write_bytes(data)  # the omega = 1 integrator under the omega = 2 key
    builds = Builds(monkeypatch)
    integrator = oscillator(omega=2.0)
    assert builds.count == 1
    integrator.pars[:] = [0.0]
    integrator.propagate_until(np.pi / 2.0)  # a quarter period of omega = 2: x = -1
    assert integrator.state[0] == pytest.approx(-1.0, abs=1e-9)


def test_the_key_changes_with_what_the_compiled_code_depends_on(cache, monkeypatch):
    x = hy.make_vars('x')
    oscillator()
    oscillator()  # the same again: no new file
    assert len(files(cache)) == 1
    variants = [{'omega': np.nextafter(1.0, 2.0)},  # one ulp in an expression
                {'tol': 1e-13}, {'compact_mode': False}, {'high_accuracy': True},
                {'t_events': [hy.t_event(x - 2.0)]},
                {'t_events': [hy.t_event(x - 2.0, direction=hy.event_direction.positive)]}]
    for count, variant in enumerate(variants, start=2):
        oscillator(**variant)
        assert len(files(cache)) == count, variant
    monkeypatch.setattr(compile_cache, 'machine', lambda: ('another heyoka or CPU',))
    oscillator()
    assert len(files(cache)) == len(variants) + 2


def test_an_integrator_with_callbacks_is_built_and_not_cached(cache):
    x = hy.make_vars('x')
    crossings = []
    events = {'t_events': [hy.t_event(x - 0.5, callback=lambda *args: False)],
              'nt_events': [hy.nt_event(x - 0.9, lambda ta, time, sign: crossings.append(time))]}
    for _ in range(2):
        integrator = oscillator(pars=[0.0], **events)
        integrator.propagate_until(10.0)
        assert integrator.time < 10.0 and crossings  # both callbacks ran
    assert files(cache) == []


def test_systems_that_print_alike_have_different_keys(cache):
    """Keys tell apart what heyoka prints alike: time and t, par[0] and p0, long sums."""
    x, t, p0 = hy.make_vars('x', 't', 'p0')
    long_sum = sum(hy.sin((i + 1.0) * x) for i in range(200))
    systems = [[(x, hy.time), (t, x)], [(x, t), (t, x)],  # the time, the variable t
               [(x, hy.par[0]), (p0, x)], [(x, p0), (p0, x)],  # p0: the parameter, a state
               [(x, long_sum * hy.cos(x)), (t, x)], [(x, long_sum * hy.sin(x)), (t, x)]]
    assert str(systems[0][0][1]) == str(systems[1][0][1])
    assert str(systems[4][0][1]) == str(systems[5][0][1])  # cut before the last term
    for count, system in enumerate(systems, start=1):
        compile_cache.taylor_adaptive(system, [0.5, 0.0], tol=1e-6, compact_mode=True)
        assert len(files(cache)) == count


def test_what_cannot_be_pickled_is_built_and_not_cached(cache):
    built = compile_cache.cached('test', (lambda: None,), lambda: 'built')  # no pickle
    assert built == 'built' and files(cache) == []


def test_the_folder_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.delenv(compile_cache.ENVIRONMENT, raising=False)
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'xdg'))
    assert compile_cache.folder() == tmp_path / 'xdg' / 'lowthrust'
    monkeypatch.setenv('XDG_CACHE_HOME', 'relative/ignored')
    monkeypatch.setenv('HOME', str(tmp_path / 'home'))
    assert compile_cache.folder() == tmp_path / 'home' / '.cache' / 'lowthrust'
    monkeypatch.setenv(compile_cache.ENVIRONMENT, str(tmp_path / 'mine'))
    assert compile_cache.folder() == tmp_path / 'mine'
    monkeypatch.setenv(compile_cache.ENVIRONMENT, '')
    assert compile_cache.folder() is None
    oscillator()  # the cache off: nothing written anywhere
    assert not (tmp_path / 'home').exists() and not (tmp_path / 'mine').exists()


def test_a_folder_that_cannot_be_written_costs_only_the_compile(tmp_path, monkeypatch):
    blocker = tmp_path / 'a file'
    blocker.write_text('')
    monkeypatch.setenv(compile_cache.ENVIRONMENT, str(blocker / 'cache'))
    integrator = oscillator()
    integrator.propagate_until(1.0)
    assert np.isfinite(integrator.state).all()


WRITER = ('import sys\nsys.path.insert(0, sys.argv[1])\n'
          'from test_compile_cache import oscillator\n'
          'oscillator().propagate_until(1.0)\n')


def test_concurrent_processes_leave_one_whole_file(cache):
    environment = {**os.environ, compile_cache.ENVIRONMENT: str(cache),
                   'PYTHONPATH': str(ROOT)}
    writers = [subprocess.Popen([sys.executable, '-c', WRITER, str(ROOT / 'test')],
                                cwd=ROOT, env=environment, stderr=subprocess.PIPE)
               for _ in range(4)]
    for writer in writers:
        assert writer.wait(timeout=300) == 0, writer.stderr.read()
    assert len(files(cache)) == 1 and files(cache)[0].endswith(compile_cache.SUFFIX)
    (path,) = cache.iterdir()
    assert compile_cache._load(path, path.name[:-len(compile_cache.SUFFIX)]) is not None


def solve_summary(folder):
    """Solve case A at 3 revolutions in a new process with the cache in `folder`."""
    environment = {**os.environ, compile_cache.ENVIRONMENT: folder}
    done = subprocess.run([sys.executable, '-m', 'lowthrust_core', 'solve', SEED_20,
                           '--set', 'revolutions=3', '--json'], cwd=ROOT, env=environment,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    for timing in ('wall_time_s', 'compile_time_s'):
        del summary[timing]
    return summary


@pytest.mark.slow  # three solves in new processes
def test_a_solve_is_bit_identical_without_the_cache_on_a_miss_and_on_a_hit(cache):
    without = solve_summary('')
    assert not cache.exists()
    assert solve_summary(str(cache)) == without  # compiled and stored
    stored = {path.name: path.stat().st_mtime_ns for path in cache.iterdir()}
    assert len(stored) >= 4  # 2 tolerances x (variational, extremal), the functions
    assert solve_summary(str(cache)) == without  # loaded
    assert {path.name: path.stat().st_mtime_ns for path in cache.iterdir()} == stored
