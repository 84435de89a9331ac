"""Transfer specifications: valid ones parse to the right numbers, invalid ones name the field."""

import copy
import math

from lowthrust_core import spec as spec_module
from lowthrust_core.spec import SpecError
from numpy.testing import assert_allclose
import pytest

SEED = {
    'name': 'seed-om-20rev',
    'problem': 'power_limited',
    'revolutions': 20,
    'central_body': {'mu_km3_s2': 398600.44, 'radius_km': 6371.0},
    'initial_orbit': {'perigee_altitude_km': 10000.0, 'apogee_altitude_km': 60000.0,
                      'inclination_deg': 30.0, 'raan_deg': 0.0, 'arg_perigee_deg': 0.0,
                      'true_longitude_deg': 150.0},
    'target_orbit': {'perigee_altitude_km': 35793.0, 'apogee_altitude_km': 35793.0,
                     'inclination_deg': 0.0, 'raan_deg': 0.0, 'arg_perigee_deg': 0.0},
    'spacecraft': {'mass_kg': 1000.0, 'thrust_n': 0.29, 'isp_s': 1800.0},
    'solver': {},
}


def seed_with(*changes):
    """Return a copy of SEED with (dotted key, value) changes; value None deletes the key."""
    data = copy.deepcopy(SEED)
    for key, value in changes:
        if value is None:
            *parents, last = key.split('.')
            node = data
            for parent in parents:
                node = node[parent]
            del node[last]
        else:
            spec_module.set_path(data, key, value)
    return data


def test_seed_parses_to_the_paper_orbits():
    spec = spec_module.parse(SEED)
    rp, ra = 16371.0, 66371.0
    assert_allclose(spec.initial_orbit.semi_major_axis_km, 0.5 * (rp + ra))
    assert_allclose(spec.initial_orbit.eccentricity, (ra - rp) / (ra + rp))
    assert_allclose(spec.target_orbit.semi_major_axis_km, 42164.0)
    assert spec.target_orbit.eccentricity == 0.0
    assert spec.solver == spec_module.SOLVER_DEFAULTS
    assert spec.units.length_m == 42164e3
    assert_allclose(spec.units.time_s, math.sqrt(42164e3 ** 3 / 398600.44e9))


def test_semi_major_axis_form_matches_apsides_form():
    data = seed_with(('initial_orbit.perigee_altitude_km', None),
                     ('initial_orbit.apogee_altitude_km', None),
                     ('initial_orbit.semi_major_axis_km', 41371.0),
                     ('initial_orbit.eccentricity', 25000.0 / 41371.0))
    by_axis, by_apsides = spec_module.parse(data), spec_module.parse(SEED)
    assert_allclose(by_axis.initial_orbit.mee(42164.0), by_apsides.initial_orbit.mee(42164.0),
                    rtol=1e-14, atol=1e-15)


def test_as_dict_round_trips():
    spec = spec_module.parse(SEED)
    assert spec_module.parse(spec.as_dict()) == spec


def test_load_applies_overrides(tmp_path):
    path = tmp_path / 'transfer.yaml'
    path.write_text('name: t\nproblem: power_limited\nrevolutions: 3\n'
                    'initial_orbit: {perigee_altitude_km: 500, apogee_altitude_km: 900,\n'
                    '                true_longitude_deg: 0}\n'
                    'target_orbit: {perigee_altitude_km: 1000, apogee_altitude_km: 1000}\n'
                    'spacecraft: {mass_kg: 100}\n'
                    'solver: {corrector_tolerance: 1e-8}\n', encoding='utf-8')
    spec = spec_module.load(path, ['revolutions=7.5', 'solver.integrator_tolerance=1e-12',
                                   'spacecraft.power_w=1500'])
    assert spec.revolutions == 7.5
    assert spec.solver['integrator_tolerance'] == 1e-12  # 1e-12 is a float (YAML 1.2)
    assert spec.solver['corrector_tolerance'] == 1e-8
    assert spec.spacecraft.jet_power_w == 1500.0


INVALID = [
    ('negative perigee altitude', [('initial_orbit.perigee_altitude_km', -10.0)],
     'initial_orbit.perigee_altitude_km'),
    ('negative apogee altitude', [('target_orbit.apogee_altitude_km', -1.0)],
     'target_orbit.apogee_altitude_km'),
    ('apogee below perigee', [('initial_orbit.apogee_altitude_km', 5000.0)],
     'initial_orbit.apogee_altitude_km'),
    ('e = 1', [('target_orbit.perigee_altitude_km', None),
               ('target_orbit.apogee_altitude_km', None),
               ('target_orbit.semi_major_axis_km', 42164.0),
               ('target_orbit.eccentricity', 1.0)], 'target_orbit.eccentricity'),
    ('e > 1', [('initial_orbit.perigee_altitude_km', None),
               ('initial_orbit.apogee_altitude_km', None),
               ('initial_orbit.semi_major_axis_km', 42164.0),
               ('initial_orbit.eccentricity', 1.5)], 'initial_orbit.eccentricity'),
    ('e < 0', [('initial_orbit.perigee_altitude_km', None),
               ('initial_orbit.apogee_altitude_km', None),
               ('initial_orbit.semi_major_axis_km', 42164.0),
               ('initial_orbit.eccentricity', -0.1)], 'initial_orbit.eccentricity'),
    ('perigee inside the body', [('initial_orbit.perigee_altitude_km', None),
                                 ('initial_orbit.apogee_altitude_km', None),
                                 ('initial_orbit.semi_major_axis_km', 10000.0),
                                 ('initial_orbit.eccentricity', 0.5)],
     'initial_orbit.semi_major_axis_km'),
    ('zero revolutions', [('revolutions', 0)], 'revolutions'),
    ('negative revolutions', [('revolutions', -3.0)], 'revolutions'),
    ('too many revolutions', [('revolutions', 1000.5)], 'revolutions'),
    ('tiny GM', [('central_body.mu_km3_s2', 1e-300)], 'central_body.mu_km3_s2'),
    ('huge GM', [('central_body.mu_km3_s2', 1e300)], 'central_body.mu_km3_s2'),
    ('huge body', [('central_body.radius_km', 1e300)], 'central_body.radius_km'),
    ('huge apogee', [('initial_orbit.apogee_altitude_km', 1e300)],
     'initial_orbit.apogee_altitude_km'),
    ('too few revolutions', [('revolutions', 1e-300)], 'revolutions'),
    ('NaN revolutions', [('revolutions', float('nan'))], 'revolutions'),
    ('NaN inclination', [('initial_orbit.inclination_deg', float('nan'))],
     'initial_orbit.inclination_deg'),
    ('infinite mass', [('spacecraft.mass_kg', float('inf'))], 'spacecraft.mass_kg'),
    ('string altitude', [('initial_orbit.perigee_altitude_km', 'high')],
     'initial_orbit.perigee_altitude_km'),
    ('boolean revolutions', [('revolutions', True)], 'revolutions'),
    ('unknown top-level key', [('revolution', 20)], 'revolution'),
    ('unknown orbit key', [('initial_orbit.eccentricty', 0.1)], 'initial_orbit.eccentricty'),
    ('unknown solver key', [('solver.tolerance', 1e-9)], 'solver.tolerance'),
    ('both orbit forms', [('initial_orbit.eccentricity', 0.1)], 'initial_orbit'),
    ('missing thrust for fuel_optimal', [('problem', 'fuel_optimal'),
                                         ('spacecraft.thrust_n', None)], 'spacecraft.thrust_n'),
    ('missing isp for min_time', [('problem', 'min_time'), ('spacecraft.isp_s', None)],
     'spacecraft.isp_s'),
    ('zero thrust', [('spacecraft.thrust_n', 0.0)], 'spacecraft.thrust_n'),
    ('negative thrust', [('spacecraft.thrust_n', -0.1)], 'spacecraft.thrust_n'),
    ('zero isp', [('spacecraft.isp_s', 0)], 'spacecraft.isp_s'),
    ('negative isp', [('spacecraft.isp_s', -1800.0)], 'spacecraft.isp_s'),
    ('zero mass', [('spacecraft.mass_kg', 0.0)], 'spacecraft.mass_kg'),
    ('denormal mass', [('spacecraft.mass_kg', 5e-324)], 'spacecraft.mass_kg'),  # unit of force 0
    ('negative mass', [('spacecraft.mass_kg', -5.0)], 'spacecraft.mass_kg'),
    ('missing mass', [('spacecraft.mass_kg', None)], 'spacecraft.mass_kg'),
    ('unknown problem', [('problem', 'max_fun')], 'problem'),
    ('missing target', [('target_orbit', None)], 'target_orbit'),
    ('missing initial longitude', [('initial_orbit.true_longitude_deg', None)],
     'initial_orbit.true_longitude_deg'),
    ('inclination 180 deg', [('target_orbit.inclination_deg', 180.0)],
     'target_orbit.inclination_deg'),
    ('tolerance out of range', [('solver.integrator_tolerance', 1e-2)],
     'solver.integrator_tolerance'),
    ('fractional iteration count', [('solver.max_newton_iterations', 2.5)],
     'solver.max_newton_iterations'),
    ('empty name', [('name', '')], 'name'),
]


@pytest.mark.parametrize('changes, field', [pytest.param(changes, field, id=case)
                                            for case, changes, field in INVALID])
def test_invalid_specification_names_the_field(changes, field):
    with pytest.raises(SpecError) as raised:
        spec_module.parse(seed_with(*changes))
    assert raised.value.field == field
    assert str(raised.value).startswith(field + ': ')
    assert raised.value.reason


@pytest.mark.parametrize('override, field', [
    ('revolutions=-1', 'revolutions'),
    ('revolutions=.nan', 'revolutions'),
    ('spacecraft.isp_s=0', 'spacecraft.isp_s'),
    ('initial_orbit.perigee_altitude_km=-200', 'initial_orbit.perigee_altitude_km'),
    ('name.first=x', 'name'),
    ('revolutions', 'revolutions'),
    ('revolutions=[', 'revolutions'),
    ('revolutions=' + '9' * 400, 'revolutions'),
    ('initial_orbit..raan_deg=1', 'initial_orbit..raan_deg=1'),
])
def test_invalid_override_names_the_field(tmp_path, override, field):
    path = tmp_path / 'seed.yaml'
    spec_module.yaml.safe_dump(SEED, path.open('w', encoding='utf-8'))
    with pytest.raises(SpecError) as raised:
        spec_module.load(path, [override])
    assert raised.value.field == field


def test_invalid_yaml_is_a_spec_error(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('name: [unclosed\n', encoding='utf-8')
    with pytest.raises(SpecError):
        spec_module.load(path)


@pytest.mark.parametrize('content, reason', [
    (b'\xff\xfe\x00binary', 'not UTF-8 text (byte 0xff at offset 0)'),
    (b'name: caf\xc3', 'not UTF-8 text (byte 0xc3 at offset 9)'),
    (b'[' * 5000, 'YAML nested too deeply'),
    (b'# nothing but a comment\n', 'empty: no transfer specification'),
    (b'revolutions: 2001-02-30', 'not valid YAML: day is out of range for month'),
    (b'a' * (spec_module.MAX_FILE_BYTES + 1), 'larger than'),
])
def test_unreadable_file_is_a_spec_error_of_the_whole_file(tmp_path, content, reason):
    path = tmp_path / 'transfer.yaml'
    path.write_bytes(content)
    with pytest.raises(SpecError) as raised:
        spec_module.load(path)
    assert raised.value.field == ''
    assert raised.value.reason.startswith(reason)


@pytest.mark.parametrize('section, field', [(None, "''"), ('initial_orbit', "initial_orbit.''"),
                                            ('solver', "solver.' '")])
def test_an_empty_key_is_named_visibly(section, field):
    """An empty or blank YAML key is refused with the key quoted (not a bare `: ...`)."""
    data = copy.deepcopy(SEED)
    key = field.rsplit('.', 1)[-1].strip("'")
    (data if section is None else data.setdefault(section, {}))[key] = 1.0
    with pytest.raises(SpecError) as raised:
        spec_module.parse(data)
    assert raised.value.field == field
    assert str(raised.value).startswith(field + ': unknown key')
