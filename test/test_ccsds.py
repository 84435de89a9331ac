"""
CCSDS messages (docs/files.md): written by `solve --save` and `load --export`, read back.

Every check reads the files back with the ccsds-ndm-py library, independently of the
writer: the OEM of case C (config/transfers/seed_ot_20rev.yaml), in KVN and in XML, gives
the states of profile.csv to 1 mm and 1e-6 m/s at epochs equal to the departure plus time_s;
its OCM, in KVN and in XML, holds one maneuver block per thrust arc of the summary (30),
starting and ending at the arcs' switch times, with the sampled acceleration and a mass
history that adds up to the propellant. ccsds-ndm-py 0.0.9 drops the physical block when it
reads an OCM in XML, so that block is read there with the standard library's XML parser.
"""


import dataclasses
import datetime
import io
import pathlib
import xml.etree.ElementTree as ElementTree

import lowthrust_core as lc
from lowthrust_core import ccsds, cli, file_names, storage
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


OEM_FILES = (file_names.OEM_FILE, file_names.OEM_XML_FILE)
OCM_FILES = (file_names.OCM_FILE, file_names.OCM_XML_FILE)


def maneuver_rows(block):
    """Return the lines of a maneuver block as numbers (ACC_INTERP, the last value, checked)."""
    assert all(line.values[-1] == 'ON' for line in block.man_lines)
    return np.array([[float(line.epoch)] + [float(v) for v in line.values[:-1]]
                     for line in block.man_lines])


def xml_physical_block(path):
    """Read INITIAL_WET_MASS and MAX_THRUST (None if absent) of an OCM in XML with ElementTree."""
    phys = ElementTree.parse(path).getroot().find('body/segment/data/phys')
    thrust = phys.find('MAX_THRUST')
    return (float(phys.find('INITIAL_WET_MASS').text),
            None if thrust is None else float(thrust.text))


def assert_oem_is_the_profile(path, profile, epoch):
    message = ccsds.read_message(path)
    segment, = message.segments
    meta = segment.metadata
    assert (meta.ref_frame, meta.time_system, meta.center_name) == ('EME2000', 'TT', 'EARTH')
    states = segment.data.state_vector_numpy
    assert states.shape == (len(profile), 6)
    times = np.array([seconds_after(epoch, text) for text in segment.data.state_vector_epochs])
    position, velocity = states[:, :3] * 1e3, states[:, 3:] * 1e3
    assert_allclose(times, profile.time_s, rtol=0, atol=1e-6)
    assert np.max(np.abs(position - profile.position_m)) <= 1e-3
    assert np.max(np.abs(velocity - profile.velocity_m_s)) <= 1e-6
    return position, velocity


@pytest.mark.slow
@pytest.mark.parametrize('name', OEM_FILES)
def test_case_c_oem_reads_back_as_profile_csv(case_c, name):
    assert_oem_is_the_profile(case_c.directory / name, case_c.profile, EPOCH)


@pytest.mark.slow
@pytest.mark.parametrize('name', OCM_FILES)
def test_case_c_ocm_carries_the_30_thrust_arcs_acceleration_and_mass(case_c, name):
    message = ccsds.read_message(case_c.directory / name)
    segment = message.segment
    assert datetime.datetime.fromisoformat(segment.metadata.epoch_tzero) == EPOCH
    data = segment.data
    profile, arcs = case_c.profile, case_c.summary['thrust_arcs']
    thrust_n = case_c.spec.spacecraft.thrust_n
    assert len(arcs) == 30 and len(data.man) == 30
    if name.endswith('.xml'):  # the library's XML reader drops the physical block
        assert data.phys is None
        assert xml_physical_block(case_c.directory / name) == (1000.0, 1.5)
    else:
        assert (data.phys.initial_wet_mass, data.phys.max_thrust) == (1000.0, 1.5)
    traj, = data.traj
    assert (traj.traj_type, traj.traj_ref_frame, traj.center_name) == ('CARTPV', 'EME2000',
                                                                       'EARTH')
    trajectory = np.array([[float(line.epoch)] + list(line.values) for line in traj.traj_lines])
    assert_allclose(trajectory[:, 0], profile.time_s, rtol=0, atol=1e-9)
    assert np.max(np.abs(trajectory[:, 1:4] * 1e3 - profile.position_m)) <= 1e-3
    delta_mass = 0.0
    for number, (arc, block) in enumerate(zip(arcs, data.man), 1):
        assert block.man_composition == ccsds.MAN_COMPOSITION and block.man_ref_frame == 'RTN'
        assert block.man_id == f'ARC_{number:03d}'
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
    for name in OEM_FILES:
        assert_oem_is_the_profile(directory / name, saved.profile, EPOCH)
    for name in OCM_FILES:
        message = ccsds.read_message(directory / name)
        block, = message.segment.data.man
        assert block.man_id == 'THRUST'
        rows = maneuver_rows(block)
        assert rows[0, 0] == 0.0
        assert rows[-1, 0] + rows[-1, 1] == pytest.approx(saved.profile.time_s[-1], rel=1e-15)
        assert_allclose(np.linalg.norm(rows[:, 3:6], axis=1) * 1e3,
                        saved.profile.acceleration_m_s2[:-1], rtol=1e-12)
        assert rows[:, 2].sum() == pytest.approx(-saved.summary['propellant_kg'], rel=1e-12)
    assert xml_physical_block(directory / file_names.OCM_XML_FILE) == (1000.0, None)
    assert ccsds.read_message(directory / file_names.OCM_FILE).segment.data.phys.max_thrust \
        is None
    for name in OEM_FILES + OCM_FILES:
        (directory / name).unlink()
    assert cli.main(['load', str(directory), '--export', '--json'], stdout=io.StringIO(),
                    stderr=err) == cli.EXIT_CONVERGED
    for name in OEM_FILES:
        assert_oem_is_the_profile(directory / name, saved.profile, ccsds.DEFAULT_EPOCH)
    for name in OCM_FILES:
        assert (directory / name).is_file()


def test_a_message_the_library_refuses_is_not_written():
    """The library's checks run on every message: an empty object name is refused."""
    spec = lc.load(CASE_A)
    spec = dataclasses.replace(spec, name='')
    profile = {name: np.linspace(0.0, 1.0, 3) + 7e6 * (name == 'x_m')
               for name in ('time_s', 'x_m', 'y_m', 'z_m', 'vx_m_s', 'vy_m_s', 'vz_m_s',
                            'accel_r_m_s2', 'accel_t_m_s2', 'accel_n_m_s2', 'mass_kg')}
    summary = {'revolutions': 1.0, 'converged': True, 'time_of_flight_days': 1.0,
               'final_true_longitude_deg': 0.0}
    with pytest.raises(ValueError, match='OBJECT_NAME'):
        ccsds.message_texts(spec, summary, profile)


@pytest.mark.parametrize('text', ['2027-03-01T06:30:00Z', 'soon', '2027-13-01T00:00:00',
                                  '2027-03-01T25:00:00'])
def test_epoch_option_is_checked(text):
    with pytest.raises(ccsds.EpochError):
        ccsds.parse_epoch(text)
