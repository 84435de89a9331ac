"""
CCSDS messages (docs/files.md): written by `solve --save` and `load --export`, read back.

Every check reads the files back with the ccsds-ndm library, independently of the writer:
the OEM of case C (config/transfers/seed_ot_20rev.yaml) gives the states of profile.csv to
1 mm and 1e-6 m/s at epochs equal to the departure plus time_s; its OCM holds one maneuver
block per thrust arc of the summary (30), starting and ending at the arcs' switch times,
with the sampled acceleration and a mass history that adds up to the propellant.
"""

import datetime
import io
import pathlib

import lowthrust_core as lc
from lowthrust_core import ccsds, cli, storage
import numpy as np
from numpy.testing import assert_allclose
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
CASE_C = ROOT / 'config/transfers/seed_ot_20rev.yaml'
CASE_A = ROOT / 'config/transfers/seed_om_20rev.yaml'
EPOCH = datetime.datetime(2027, 3, 1, 6, 30, 0)


@pytest.fixture(scope='module')
def case_c(tmp_path_factory):
    solution = lc.solve(lc.load(CASE_C))
    assert solution.converged, solution.message
    return storage.load(storage.save(solution, tmp_path_factory.mktemp('c') / 'c',
                                     epoch=EPOCH))


def seconds_after(epoch, text):
    return (datetime.datetime.fromisoformat(text) - epoch).total_seconds()


def maneuver_rows(block):
    return np.array([[float(value) for value in line.split()[:-1]] for line in block.man_line])


def assert_oem_is_the_profile(path, profile, epoch):
    message = ccsds.read_message(path)
    segment, = message.body.segment
    meta = segment.metadata
    assert (meta.ref_frame, meta.time_system, meta.center_name) == ('EME2000', 'TT', 'EARTH')
    states = segment.data.state_vector
    assert len(states) == len(profile)
    times = np.array([seconds_after(epoch, state.epoch) for state in states])
    position = np.array([[s.x.value, s.y.value, s.z.value] for s in states]) * 1e3
    velocity = np.array([[s.x_dot.value, s.y_dot.value, s.z_dot.value] for s in states]) * 1e3
    assert_allclose(times, profile.time_s, rtol=0, atol=1e-6)
    assert np.max(np.abs(position - profile.position_m)) <= 1e-3
    assert np.max(np.abs(velocity - profile.velocity_m_s)) <= 1e-6
    return position, velocity


@pytest.mark.slow
def test_case_c_oem_reads_back_as_profile_csv(case_c):
    assert_oem_is_the_profile(case_c.directory / ccsds.OEM_FILE, case_c.profile, EPOCH)


@pytest.mark.slow
def test_case_c_ocm_carries_the_30_thrust_arcs_acceleration_and_mass(case_c):
    message = ccsds.read_message(case_c.directory / ccsds.OCM_FILE)
    segment = message.body.segment
    assert datetime.datetime.fromisoformat(segment.metadata.epoch_tzero) == EPOCH
    data = segment.data
    profile, arcs = case_c.profile, case_c.summary['thrust_arcs']
    thrust_n = case_c.spec.spacecraft.thrust_n
    assert len(arcs) == 30 and len(data.man) == 30
    assert data.phys.initial_wet_mass.value == 1000.0 and data.phys.max_thrust.value == 1.5
    traj, = data.traj
    trajectory = np.array([[float(v) for v in line.split()] for line in traj.traj_line])
    assert_allclose(trajectory[:, 0], profile.time_s, rtol=0, atol=1e-9)
    assert np.max(np.abs(trajectory[:, 1:4] * 1e3 - profile.position_m)) <= 1e-3
    delta_mass = 0.0
    for arc, block in zip(arcs, data.man):
        assert block.man_composition == ccsds.MAN_COMPOSITION and block.man_ref_frame == 'RTN'
        rows = maneuver_rows(block)
        start, end = arc['start_time_days'] * 86400.0, arc['end_time_days'] * 86400.0
        assert rows[0, 0] == pytest.approx(start, abs=1e-6)
        assert rows[-1, 0] + rows[-1, 1] == pytest.approx(end, abs=1e-6)
        assert_allclose(rows[:-1, 0] + rows[:-1, 1], rows[1:, 0], rtol=1e-15)
        sampled = np.searchsorted(profile.time_s, rows[1:, 0])
        assert_allclose(np.linalg.norm(rows[1:, 3:6], axis=1) * 1e3,
                        profile.acceleration_m_s2[sampled], rtol=1e-12)
        assert np.all(profile.throttle[sampled] > 0.5)  # every line is on the arc
        mass_at_start = 1000.0 + delta_mass
        assert np.linalg.norm(rows[0, 3:6]) * 1e3 * mass_at_start == pytest.approx(
            thrust_n, rel=1e-6)
        delta_mass += rows[:, 2].sum()
    assert delta_mass == pytest.approx(-case_c.summary['propellant_kg'], abs=1e-3)


@pytest.mark.slow  # a solve and the files of two commands
def test_power_limited_messages_from_the_cli_and_load_export(tmp_path):
    directory = tmp_path / 'a3'
    err = io.StringIO()
    status = cli.main(['solve', str(CASE_A), '--set', 'revolutions=3', '--save',
                       str(directory), '--json', '--epoch', '2027-03-01T06:30:00'],
                      stdout=io.StringIO(), stderr=err)
    assert status == cli.EXIT_CONVERGED, err.getvalue()
    saved = storage.load(directory)
    assert_oem_is_the_profile(directory / ccsds.OEM_FILE, saved.profile, EPOCH)
    block, = ccsds.read_message(directory / ccsds.OCM_FILE).body.segment.data.man
    rows = maneuver_rows(block)
    assert rows[0, 0] == 0.0
    assert rows[-1, 0] + rows[-1, 1] == pytest.approx(saved.profile.time_s[-1], rel=1e-15)
    assert_allclose(np.linalg.norm(rows[:, 3:6], axis=1) * 1e3,
                    saved.profile.acceleration_m_s2[:-1], rtol=1e-12)
    assert rows[:, 2].sum() == pytest.approx(-saved.summary['propellant_kg'], rel=1e-12)
    (directory / ccsds.OEM_FILE).unlink()
    assert cli.main(['load', str(directory), '--export', '--json'], stdout=io.StringIO(),
                    stderr=err) == cli.EXIT_CONVERGED
    assert_oem_is_the_profile(directory / ccsds.OEM_FILE, saved.profile, ccsds.DEFAULT_EPOCH)


@pytest.mark.parametrize('text', ['2027-03-01T06:30:00Z', 'soon', '2027-13-01T00:00:00',
                                  '2027-03-01T25:00:00'])
def test_epoch_option_is_checked(text):
    with pytest.raises(ccsds.EpochError):
        ccsds.parse_epoch(text)
