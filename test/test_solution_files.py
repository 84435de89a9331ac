"""
Solution files, figures and the load / plot commands (docs/files.md).

Writers and readers: every column of profile.csv is present with its unit in its name and
reads back exactly (shortest round-trip repr), the columns agree with each other (time in
days, degrees, apsides, |r| from the elements), spec.yaml and costates.json round-trip.
Closing the loop: the control rebuilt from profile.csv alone, flown in Cartesian coordinates
by the certificate, reaches the target as well as the solver's own samples do; a solve
warm-started from a saved solution converges in at most 3 Newton steps. Figures are drawn
headless and the CLI is run as a subprocess without a display.
"""

import contextlib
import io
import json
import os
import pathlib
import subprocess
import sys

import lowthrust_core as lc
from lowthrust_core import (atomic, ccsds, certificate, cli, continuation, file_names, plots,
                            replay, storage, sweep_files)
import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
OM_CASE = ('config/transfers/seed_om_20rev.yaml', ['revolutions=3'])
OT_CASE = ('config/transfers/seed_ot_20rev.yaml', ['revolutions=5', 'spacecraft.thrust_n=4.0'])
"""A 3-revolution power-limited case A and a 5-revolution fuel-optimal case C with 4 N
(four thrust arcs, about 8 s): short enough for the test suite."""
FREE_CASE = (OT_CASE[0], OT_CASE[1] + ['angular_range=free'])
"""The same fuel-optimal case over a free range: it flies 4.99933 revolutions from the
guess 5, so a file that names the guess instead of the range flown is caught."""

ISSUE_COLUMNS = ('time_s', 'time_days', 'k_rad', 'revolutions', 'pitch_deg', 'yaw_deg',
                 'throttle', 'acceleration_m_s2', 'mass_kg', 'p_m', 'ex', 'ey', 'ix', 'iy',
                 'L_rad', 'a_m', 'e', 'i_deg', 'raan_deg', 'arg_perigee_deg',
                 'perigee_radius_m', 'apogee_radius_m', 'x_m', 'y_m', 'z_m', 'vx_m_s',
                 'vy_m_s', 'vz_m_s', 'accel_r_m_s2', 'accel_t_m_s2', 'accel_n_m_s2')
"""The columns docs/files.md lists for profile.csv (the RTN thrust acceleration included)."""
UNIT_SUFFIXES = {'s': '_s', 'day': '_days', 'rad': '_rad', 'deg': '_deg', 'm/s^2': '_m_s2',
                 'kg': '_kg', 'm': '_m', 'm/s': '_m_s'}


@pytest.fixture(scope='module')
def om_solution():
    return lc.solve(lc.load(ROOT / OM_CASE[0], OM_CASE[1]))


@pytest.fixture(scope='module')
def ot_solution():
    solution = lc.solve(lc.load(ROOT / OT_CASE[0], OT_CASE[1]))
    assert solution.converged, solution.message
    return solution


@pytest.fixture(scope='module')
def om_saved(om_solution, tmp_path_factory):
    return storage.load(storage.save(om_solution, tmp_path_factory.mktemp('om')))


@pytest.fixture(scope='module')
def ot_saved(ot_solution, tmp_path_factory):
    return storage.load(storage.save(ot_solution, tmp_path_factory.mktemp('ot')))


@pytest.fixture(scope='module')
def free_saved(tmp_path_factory):
    solution = lc.solve(lc.load(ROOT / FREE_CASE[0], FREE_CASE[1]))
    assert solution.converged, solution.message
    return storage.load(storage.save(solution, tmp_path_factory.mktemp('free') / 'free',
                                     epoch=ccsds.DEFAULT_EPOCH))


def flown_phrase(saved):
    """Return how the files name the range flown of a saved solution (from its summary)."""
    return f'{saved.summary["revolutions"]:.6g} revolutions flown'


@pytest.mark.slow
def test_free_range_messages_name_the_range_flown(free_saved):
    """Every CCSDS message says the revolutions flown, the flight time and the longitude."""
    summary, spec = free_saved.summary, free_saved.spec
    assert abs(summary['revolutions'] - spec.revolutions) > 1e-4  # the range moved
    assert summary['revolutions'] == pytest.approx(free_saved.profile.revolutions[-1],
                                                   rel=1e-12)
    expected = [flown_phrase(free_saved), f'(free range, guess {spec.revolutions:g})',
                f'time of flight {summary["time_of_flight_days"]:.6f} days',
                f'arrival true longitude {summary["final_true_longitude_deg"] % 360:.6f} deg']
    for name, _, _ in file_names.CCSDS_FILES:
        comment = ccsds.read_message(free_saved.directory / name).header.comment[0]
        for text in expected:
            assert text in comment, (name, text, comment)
        assert f', {spec.revolutions:g} revolutions' not in comment, (name, comment)
    time_days = free_saved.profile.time_days[-1]
    assert summary['time_of_flight_days'] == pytest.approx(time_days, rel=1e-12)


@pytest.mark.slow
def test_free_range_figures_and_switching_file_follow_the_range_flown(free_saved):
    """Each figure's title names the range flown; switching.csv spans it."""
    for name, build in plots.BUILDERS.items():
        figure = build(free_saved)
        title = figure.get_suptitle()
        assert title.startswith(f'{free_saved.spec.name}: fuel_optimal, '
                                f'{flown_phrase(free_saved)} (free range, guess 5), '
                                f'{free_saved.summary["time_of_flight_days"]:.2f} days'), \
            (name, title)
    switching = free_saved.switching
    assert switching.revolutions[-1] == pytest.approx(free_saved.summary['revolutions'],
                                                      rel=1e-9)
    assert len(switching) == int(np.ceil(360 * free_saved.summary['revolutions'])) + 1


@pytest.mark.slow
def test_readable_table_of_a_free_range_solve(free_saved):
    """The table says the range flown, the guess, the arcs and the certificate's verdict."""
    summary, spec = free_saved.summary, free_saved.spec
    rows = dict(line.split('  ', 1) for line in cli.format_summary(summary, spec).splitlines())
    rows = {label.strip(): text.strip() for label, text in rows.items()}
    assert rows['revolutions flown'] == f'{summary["revolutions"]:.6g}'
    assert rows['revolutions guessed'].startswith(f'{spec.revolutions:g} (free range')
    assert rows['thrust arcs'] == str(len(summary['thrust_arcs'])) == '4'
    found = summary['certificate']
    verdict = found['max_element_error'] <= certificate.PASS_TOLERANCE
    assert summary['certificate_passes'] is verdict is True
    assert rows['certificate'].startswith(f'{found["max_element_error"]:.1e} (passes 1e-06)')


def help_text(*command):
    """Return the help that `lowthrust COMMAND --help` prints (run in this process)."""
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout), pytest.raises(SystemExit):
        cli.build_parser('lowthrust').parse_args([*command, '--help'])
    return stdout.getvalue()


@pytest.mark.slow
def test_every_file_save_writes_is_named_in_the_help_and_the_docs(om_saved, ot_saved):
    """The files written are those of file_names.SOLUTION_FILES, named by help and docs."""
    written = {path.name for saved in (om_saved, ot_saved) for path in saved.directory.iterdir()}
    listed = [name for name, _ in file_names.SOLUTION_FILES]
    assert written == set(listed)
    assert file_names.SWITCHING_FILE in written - {p.name for p in om_saved.directory.iterdir()}
    usage = ' '.join(help_text('solve').split())
    docs = (ROOT / 'docs' / 'files.md').read_text()
    for name in listed:
        assert name in usage and f'`{name}`' in docs, name
    export = ' '.join(help_text('load').split())
    for name, _, _ in file_names.CCSDS_FILES:
        assert name in export, name


def test_sweep_parameters_are_named_in_the_help_and_the_docs():
    """`lowthrust --help`, `sweep --help` and docs/files.md name every swept parameter."""
    top = ' '.join(help_text().split())
    sweep_help = ' '.join(help_text('sweep').split())
    outputs = (ROOT / 'docs' / 'files.md').read_text().split('## Sweep outputs', 1)[1]
    for name, (key, label) in sweep_files.PARAMETERS.items():
        assert label in top, label
        assert f'--{name.replace("_", "-")}' in sweep_help and key in sweep_help, name
        assert f'`{name}`' in outputs.split('\n\n', 2)[1], name


@pytest.mark.slow
def test_profile_header_names_every_column_with_its_unit(om_saved, ot_saved):
    header = (om_saved.directory / 'profile.csv').read_text().splitlines()[0].split(',')
    assert header == list(storage.PROFILE_UNITS)
    for name in ISSUE_COLUMNS:
        assert name in header, name
    for name, unit in storage.PROFILE_UNITS.items():
        if unit != '1':
            assert name.endswith(UNIT_SUFFIXES[unit]), (name, unit)
    ot_header = (ot_saved.directory / 'profile.csv').read_text().splitlines()[0].split(',')
    assert ot_header == list(storage.PROFILE_UNITS) + [storage.SWITCHING_COLUMN]


@pytest.mark.parametrize('which', ['om', pytest.param('ot', marks=pytest.mark.slow)])
def test_profile_values_read_back_exactly(which, request):
    solution = request.getfixturevalue(f'{which}_solution')
    saved = request.getfixturevalue(f'{which}_saved')
    written = storage.profile_columns(solution)
    assert list(saved.profile.columns) == list(written)
    for name, values in written.items():
        assert_array_equal(saved.profile[name], values, err_msg=name)
    step = np.diff(saved.profile.k_rad)
    assert_allclose(step, np.radians(storage.PROFILE_STEP_DEG), rtol=1e-9)
    assert len(saved.profile) == int(360 * solution.spec.revolutions) + 1


def test_profile_columns_agree_with_each_other(om_saved):
    profile = om_saved.profile
    assert_array_equal(profile.time_days, profile.time_s / 86400.0)
    assert_allclose(profile.revolutions, (profile.k_rad - profile.k_rad[0]) / (2 * np.pi))
    assert_allclose(profile.perigee_radius_m, profile.a_m * (1 - profile.e), rtol=1e-14)
    assert_allclose(profile.apogee_radius_m, profile.a_m * (1 + profile.e), rtol=1e-14)
    assert_allclose(profile.p_m, profile.a_m * (1 - profile.e ** 2), rtol=1e-12)
    assert_allclose(profile.e, np.hypot(profile.ex, profile.ey), rtol=1e-14)
    assert_allclose(np.tan(np.radians(profile.i_deg) / 2), np.hypot(profile.ix, profile.iy),
                    rtol=1e-12, atol=1e-15)
    q = 1 + profile.ex * np.cos(profile.L_rad) + profile.ey * np.sin(profile.L_rad)
    assert_allclose(np.linalg.norm(profile.position_m, axis=1), profile.p_m / q, rtol=1e-12)
    rtn = profile.accel_rtn_m_s2
    assert_allclose(np.linalg.norm(rtn, axis=1), profile.acceleration_m_s2, rtol=1e-12)
    assert_allclose(np.tan(np.radians(profile.pitch_deg)), rtn[:, 0] / rtn[:, 1], rtol=1e-9)
    assert_allclose(np.sin(np.radians(profile.yaw_deg)), rtn[:, 2] / np.linalg.norm(rtn, axis=1),
                    rtol=1e-9, atol=1e-15)
    # The departure row is the initial orbit of the spec (perigee 10 000 km altitude).
    assert profile.perigee_radius_m[0] == pytest.approx((6371.0 + 10000.0) * 1e3, rel=1e-12)
    assert profile.i_deg[0] == pytest.approx(30.0, rel=1e-12)
    assert profile.mass_kg[0] == 1000.0 and np.all(np.diff(profile.mass_kg) < 0)


def test_summary_spec_and_costates_round_trip(om_solution, om_saved):
    assert om_saved.spec == om_solution.spec
    assert om_saved.summary == storage.json_ready(om_solution.summary())
    assert_array_equal(om_saved.costates, om_solution.costates)
    restart = om_saved.restart
    assert restart['problem'] == 'power_limited' and restart['converged'] is True
    assert restart['costate_names'] == list(storage.COSTATE_NAMES[:6])
    assert restart['kf_rad'] == pytest.approx(om_solution.trajectory.geometry.kf, rel=1e-15)
    assert restart['canonical_units']['length_m'] == om_solution.spec.units.length_m


@pytest.mark.slow
def test_switching_file_is_uniform_in_s_and_matches_the_throttle(ot_solution, ot_saved):
    table = ot_saved.switching
    assert table is not None
    s = table.s_canonical
    assert_allclose(np.diff(s), s[-1] / (len(s) - 1), rtol=1e-9)
    assert s[0] == 0.0 and np.all(np.diff(table.k_rad) > 0)
    geometry = ot_solution.trajectory.geometry
    assert table.k_rad[0] == pytest.approx(geometry.k0, abs=1e-12)
    assert table.k_rad[-1] == pytest.approx(geometry.kf, abs=1e-9)
    switching = table[storage.SWITCHING_COLUMN]
    clear = np.abs(switching) > 1e-6
    assert_array_equal((table.throttle > 0.5)[clear], (switching > 0)[clear])


def test_om_profile_control_reaches_the_target_as_well_as_the_solver(om_solution, om_saved):
    solver_flown = certificate.certify_solution(om_solution)
    csv_flown = replay.certify_profile(om_saved)
    assert csv_flown.max_element_error <= 1e-9
    assert csv_flown.max_element_error <= 2 * solver_flown.max_element_error + 1e-12
    assert abs(csv_flown.longitude_error_rad) <= 1e-9
    assert csv_flown.final_time_s == pytest.approx(solver_flown.final_time_s, rel=1e-14)


@pytest.mark.slow
def test_ot_profile_thrust_arcs_are_the_solver_switches(ot_solution, ot_saved):
    exact = np.array(ot_solution.trajectory.thrust_arcs())
    from_csv = np.array(replay.profile_thrust_arcs(ot_saved.profile))
    assert exact.shape == from_csv.shape and len(exact) >= 3
    assert_allclose(from_csv, exact, atol=1e-6)


@pytest.mark.slow
def test_ot_profile_control_reaches_the_target_as_well_as_the_solver(ot_solution, ot_saved):
    solver_flown = ot_solution.certificate
    csv_flown = replay.certify_profile(ot_saved)
    assert csv_flown.max_element_error <= 1e-6
    assert csv_flown.max_element_error <= 10 * solver_flown['max_element_error']
    assert csv_flown.final_mass_kg == pytest.approx(solver_flown['final_mass_kg'], abs=1e-4)
    assert csv_flown.final_mass_kg == pytest.approx(ot_saved.profile.mass_kg[-1], abs=1e-4)


@pytest.fixture
def newton_steps(monkeypatch):
    """Count the Newton updates of every corrector call of the continuation."""
    steps = []
    original = continuation.newton

    def counting(*args, **kwargs):
        outcome = original(*args, **kwargs)
        steps.append(outcome[-1])
        return outcome
    monkeypatch.setattr(continuation, 'newton', counting)
    return steps


@pytest.mark.parametrize('which', ['om', pytest.param('ot', marks=pytest.mark.slow)])
def test_warm_start_from_saved_files_takes_at_most_3_newton_steps(which, request):
    saved = request.getfixturevalue(f'{which}_saved')
    newton_steps = request.getfixturevalue('newton_steps')
    solution = lc.solve(saved.spec, initial_costates=saved.costates)
    assert solution.converged, solution.message
    assert sum(newton_steps) <= 3, newton_steps
    assert solution.stats['propagations'] <= 8
    assert solution.stats['propagations'] < saved.summary['propagations']  # a cold solve's
    assert solution.max_residual <= saved.spec.solver['residual_tolerance']
    assert_allclose(solution.costates, saved.costates, rtol=1e-6, atol=1e-9)


def test_a_failed_save_leaves_the_previous_directory(om_solution, tmp_path, monkeypatch):
    directory = tmp_path / 'om'
    storage.save(om_solution, directory)
    before = {path.name: path.read_bytes() for path in directory.iterdir()}
    calls = []

    def failing_fsync(descriptor):
        calls.append(descriptor)
        if len(calls) == 2:
            raise OSError('disk full')
    monkeypatch.setattr(atomic.os, 'fsync', failing_fsync)
    with pytest.raises(OSError):
        storage.save(om_solution, directory)
    assert len(calls) == 2
    after = {path.name: path.read_bytes() for path in directory.iterdir()}
    assert after == before
    assert [path.name for path in tmp_path.iterdir()] == ['om']  # no staging left behind
    storage.load(directory)


def test_save_refuses_to_replace_a_directory_of_other_files(om_solution, tmp_path):
    (tmp_path / 'notes.txt').write_text('mine\n', encoding='utf-8')
    with pytest.raises(storage.SolutionFileError) as error:
        storage.save(om_solution, tmp_path)
    assert 'not a solution directory' in error.value.reason
    assert [path.name for path in tmp_path.iterdir()] == ['notes.txt']


def test_load_puts_back_a_directory_left_aside(om_saved, tmp_path):
    aside = tmp_path / '.om.old-x1'
    aside.mkdir()
    for path in om_saved.directory.iterdir():
        (aside / path.name).write_bytes(path.read_bytes())
    saved = storage.load(tmp_path / 'om')
    assert not aside.exists()
    assert_array_equal(saved.costates, om_saved.costates)


@pytest.mark.slow  # a solve and its figures
def test_a_refused_constant_thrust_solve_is_saved_and_drawn_as_power_limited(tmp_path):
    spec = lc.load(ROOT / OT_CASE[0], ['revolutions=3', 'spacecraft.thrust_n=0.05'])
    solution = lc.solve(spec)
    assert solution.status == 'infeasible'
    saved = storage.load(storage.save(solution, tmp_path))
    assert not saved.constant_thrust and not saved.converged and saved.switching is None
    assert len(saved.costates) == 7
    written = plots.plot_saved(saved)
    assert 'switching' not in [path.stem for path in written]


def test_load_names_the_missing_file(om_saved, tmp_path):
    for name in ('spec.yaml', 'summary.json', 'profile.csv'):
        (tmp_path / name).write_bytes((om_saved.directory / name).read_bytes())
    with pytest.raises(storage.SolutionFileError) as error:
        storage.load(tmp_path)
    assert error.value.path.endswith('costates.json')


@pytest.mark.slow
def test_figures_are_written_headless(om_saved, ot_saved, tmp_path):
    from matplotlib import image
    om_files = plots.plot_saved(om_saved, tmp_path / 'om')
    ot_files = plots.plot_saved(ot_saved, tmp_path / 'ot')
    assert [path.stem for path in om_files] == [
        name for name in plots.FIGURES if name != 'switching']
    assert [path.stem for path in ot_files] == list(plots.FIGURES)
    for path in om_files + ot_files:
        assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        height, width, _ = image.imread(path).shape
        assert width >= 800 and height >= 400, path
    plots.plot_saved(om_saved, tmp_path / 'ot')  # no stale figure of the other problem
    assert not (tmp_path / 'ot' / 'switching.png').exists()


def run_cli(*args):
    env = {key: value for key, value in os.environ.items() if key not in ('DISPLAY',
                                                                          'MPLBACKEND')}
    return subprocess.run([sys.executable, '-m', 'lowthrust_core', *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope='module')
def cli_directory(tmp_path_factory):
    directory = tmp_path_factory.mktemp('cli') / 'om3'
    done = run_cli('solve', str(ROOT / OM_CASE[0]), '--set', OM_CASE[1][0], '--save',
                   str(directory), '--plots', '--json')
    assert done.returncode == cli.EXIT_CONVERGED, done.stderr
    return directory, json.loads(done.stdout)


@pytest.mark.slow
def test_cli_solve_save_plots_writes_files_and_keeps_stdout_json(cli_directory):
    directory, summary = cli_directory
    names = {path.name for path in directory.iterdir()}
    assert {'summary.json', 'profile.csv', 'spec.yaml', 'costates.json', 'control.png',
            'apsides.png', 'eccentricity_inclination.png', 'projections.png'} <= names
    assert not any(name.startswith('.') for name in names)
    assert json.loads((directory / 'summary.json').read_text()) == summary


@pytest.mark.slow
def test_cli_load_prints_the_saved_summary(cli_directory):
    directory, summary = cli_directory
    done = run_cli('load', str(directory), '--json')
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == summary
    done = run_cli('load', str(directory), '--certify')
    assert done.returncode == 0, done.stderr
    assert 'converged' in done.stdout and 'profile samples' in done.stdout
    assert '1081 (31 columns, 3 revolutions)' in done.stdout
    assert 'profile.csv flown' in done.stdout


@pytest.mark.slow
def test_cli_plot_writes_the_figures(cli_directory):
    directory, _ = cli_directory
    for path in directory.glob('*.png'):
        path.unlink()
    done = run_cli('plot', str(directory))
    assert done.returncode == 0, done.stderr
    printed = [pathlib.Path(line) for line in done.stdout.split()]
    assert [path.name for path in printed] == [
        'control.png', 'apsides.png', 'eccentricity_inclination.png', 'projections.png']
    assert all(path.stat().st_size > 10000 for path in printed)


@pytest.mark.slow
def test_cli_warm_start_and_bad_directories(cli_directory, tmp_path):
    directory, _ = cli_directory
    done = run_cli('solve', str(directory / 'spec.yaml'), '--warm-start', str(directory),
                   '--json')
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)['propagations'] <= 8
    for command in ('load', 'plot'):
        done = run_cli(command, str(tmp_path))
        assert done.returncode == cli.EXIT_INVALID
        assert done.stdout == '' and 'spec.yaml' in done.stderr
    done = run_cli('solve', OM_CASE[0], '--plots')
    assert done.returncode == cli.EXIT_INVALID and '--save' in done.stderr


def test_figure_helpers_split_arcs_and_wrap_angles():
    thrust, coast = plots.split_arcs([True, True, False, False, True], np.arange(5.0))
    assert_array_equal(thrust, [0, 1, 2, np.nan, 4])
    assert_array_equal(coast, [np.nan, np.nan, 2, 3, 4])
    assert_array_equal(plots.pitch_for_display([-100.0, 179.0, 181.0, -179.0]),
                       [260.0, 179.0, 181.0, 181.0])
    assert_array_equal(plots.break_wraps([0.0, 10.0, 200.0, 210.0]), [0, np.nan, 200, 210])
    revolutions = np.linspace(0.0, 400.0, 400 * 36 + 1)
    stride, drawn = plots.revolution_stride(revolutions, 400)
    assert stride == 10
    assert drawn[revolutions == 0.5].all() and drawn[revolutions == 10.5].all()
    assert not drawn[revolutions == 5.5].any() and drawn[revolutions == 399.5].all()


@pytest.mark.parametrize('change, reason', [
    ({'costates': None}, 'costates: not a list'),
    ({'costates': [1.0, 'x', 0, 0, 0, 0]}, 'costates: not a list'),
    ({'format_version': 'one'}, 'format version'),
])
def test_load_names_a_malformed_costates_file(om_saved, tmp_path, change, reason):
    for path in om_saved.directory.iterdir():
        (tmp_path / path.name).write_bytes(path.read_bytes())
    restart = dict(om_saved.restart, **change)
    (tmp_path / 'costates.json').write_text(json.dumps(restart), encoding='utf-8')
    with pytest.raises(storage.SolutionFileError) as error:
        storage.load(tmp_path)
    assert error.value.path.endswith('costates.json') and error.value.reason.startswith(reason)


def test_save_refuses_to_replace_the_current_folder(om_solution, tmp_path, monkeypatch):
    directory = storage.save(om_solution, tmp_path / 'om')
    before = {path.name: path.read_bytes() for path in directory.iterdir()}
    monkeypatch.chdir(directory)
    with pytest.raises(storage.SolutionFileError) as error:
        storage.save(om_solution, '.')
    assert 'current folder' in error.value.reason
    assert {path.name: path.read_bytes() for path in directory.iterdir()} == before


@pytest.mark.slow
def test_figures_shade_the_eclipses_of_a_profile_with_a_shadow(ot_saved):
    """Figures (a) and (d) shade in grey exactly the samples where nu < 1/2."""
    import copy
    from matplotlib.colors import to_rgba
    from lowthrust_core.solution import eclipse_summary
    saved = copy.copy(ot_saved)
    profile = copy.copy(ot_saved.profile)
    profile.columns = dict(profile.columns)
    position = profile.position_m
    behind = position[:, 0] < 0.0  # a hard cylindrical shadow of a Sun along +x
    dark = behind & (np.hypot(position[:, 1], position[:, 2]) < saved.spec.body_radius_km * 1e3)
    profile.columns['shadow'] = np.where(dark, 0.0, 1.0)
    saved.profile = profile
    spans = plots.true_spans(dark)
    assert len(spans) == eclipse_summary(profile)['eclipse_count'] > 0
    expected = [(profile.revolutions[a], profile.revolutions[b]) for a, b in spans]
    grey = to_rgba(plots.ECLIPSE_COLOR)[:3]
    for figure, panels in ((plots.control_figure(saved), 3), (plots.switching_figure(saved), 1)):
        drawn = [patch.get_x() for axes in figure.axes for patch in axes.patches
                 if patch.get_facecolor()[:3] == grey]
        widths = [patch.get_width() for axes in figure.axes for patch in axes.patches
                  if patch.get_facecolor()[:3] == grey]
        per_panel = len(drawn) // len(expected)
        assert per_panel >= panels and len(drawn) == per_panel * len(expected)
        assert np.ravel(sorted(zip(drawn, widths))[::per_panel]) == pytest.approx(
            np.ravel([(a, b - a) for a, b in expected]), rel=1e-12)
        assert plots.ECLIPSE_NOTE in ' '.join(axes.get_title() for axes in figure.axes)
    assert plots.eclipse_mask(ot_saved) is None  # the sunlit transfer shades nothing
