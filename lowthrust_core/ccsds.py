"""
CCSDS Navigation Data Messages of a solution: the OEM (ephemeris) and the OCM (with thrust).

Built, validated and written with the ccsds-ndm-py library (`ccsds_ndm`, MPL-2.0; CCSDS
502.0-B-3, ODM 3.0), never formatted by hand, each message in KVN and in XML (the names in
`file_names.CCSDS_FILES`); the reference with excerpts is docs/files.md ("CCSDS messages").

- `trajectory.oem`, `trajectory.oem.xml` (OEM 3.0): one segment, the Cartesian state of
  every profile.csv row (position km, velocity km/s, as CCSDS wants them).
- `trajectory.ocm`, `trajectory.ocm.xml` (OCM 3.0): the same states as a CARTPV trajectory
  block with times relative to EPOCH_TZERO, the physical block (initial wet mass, maximum
  thrust), and the thrust: one maneuver block per thrust arc of a constant-thrust solution
  (MAN_ID ARC_001, ...), one for the whole transfer otherwise; each line is TIME_RELATIVE
  [s], MAN_DURA [s], DELTA_MASS [kg], ACC_X/Y/Z [km/s**2] in the RTN frame, ACC_INTERP ON
  (interpolate linearly to the next line).

The header says what the solution is, read from its summary (`solution_comment`): the
revolutions flown (and the guess of a free range), the flight time, the arrival longitude.
Every message is checked by the library before it is written (`Oem.validate`, the writer's
own checks) and once written (parsed back by `ccsds_ndm.from_str`).

Frame (REF_FRAME EME2000): the positions are in the inertial frame the orbit elements of
the specification are given in; lowthrust models no precession or nutation, so that frame
does not turn. It is EME2000 when the elements are referred to the mean equator and
equinox of J2000.0; elements of the equator and equinox of date differ from it by the
precession since 2000 (about 50 arcsec per year in longitude) and the nutation.

Epochs (TIME_SYSTEM TT): the departure is at `epoch` (default DEFAULT_EPOCH, J2000.0), and
every sample at the departure plus its time since departure in SI seconds (TT is uniform:
no leap seconds), printed to the microsecond.

The library and numpy are imported by the functions that build or read a message, not with
this module: the command line imports it for its epoch option, and `lowthrust --help` or a
solve without `--save` should not pay for them.
"""


import datetime

from . import file_names

DEFAULT_EPOCH = datetime.datetime(2000, 1, 1, 12, 0, 0)
"""Departure epoch when none is given: J2000.0, 2000-01-01T12:00:00 TT."""
TIME_SYSTEM = 'TT'
REF_FRAME = 'EME2000'
EARTH_MU_KM3_S2 = 398600.4418
"""Earth's GM [km^3/s^2]; a central body within MU_TOLERANCE of it is named EARTH."""
MU_TOLERANCE = 1e-6
ORIGINATOR = 'LOWTHRUST'
FRAME_COMMENT = ('Positions in the inertial frame of the orbit elements of spec.yaml (no '
                 'precession or nutation modelled): EME2000 when those elements are referred '
                 'to the mean equator and equinox of J2000.0')
EPOCH_COMMENT = 'Epochs in TT: the departure epoch plus the time since departure in SI seconds'
MAN_COMPOSITION = 'TIME_RELATIVE,MAN_DURA,DELTA_MASS,ACC_X,ACC_Y,ACC_Z,ACC_INTERP'
MAN_COMMENT = ('MAN_DURA s, DELTA_MASS kg, ACC_X/Y/Z km/s**2 in RTN (radial, transverse, '
               'normal of the osculating orbit); lines are the samples of profile.csv')


class EpochError(ValueError):
    """An epoch option that is not an ISO 8601 date and time without a time zone."""


class MessageError(ValueError):
    """A message that ccsds-ndm-py finds invalid (a defect of this writer)."""


def parse_epoch(text):
    """
    Read a departure epoch 'YYYY-MM-DDTHH:MM:SS[.ffffff]' (TT, no time zone).

    :raise EpochError: when the text is not such a date and time.
    """
    try:
        epoch = datetime.datetime.fromisoformat(text)
    except ValueError:
        raise EpochError(f'not an ISO 8601 date and time: {text!r}') from None
    if epoch.tzinfo is not None:
        raise EpochError(f'give the epoch without a time zone (it is in {TIME_SYSTEM}): '
                         f'{text!r}')
    return epoch


def format_epoch(epoch, seconds=0.0):
    """Return the CCSDS date string [TT] of `seconds` [s] after `epoch` (microseconds)."""
    moment = epoch + datetime.timedelta(seconds=float(seconds))
    return moment.strftime('%Y-%m-%dT%H:%M:%S.%f')


def center_name(spec):
    """Return EARTH for the Earth's GM, UNKNOWN otherwise (the GM is in the comments)."""
    close = abs(spec.mu_km3_s2 / EARTH_MU_KM3_S2 - 1.0) <= MU_TOLERANCE
    return 'EARTH' if close else 'UNKNOWN'


def solution_comment(spec, summary):
    """
    Return the first header comment: the solution as flown, read from its summary.

    The revolutions flown (`summary['revolutions']`, the optimised range of a free one, then
    the guess it started from), the time of flight and the arrival true longitude in
    [0, 360) deg; the status when the solve did not converge.
    """
    flown = f'{summary["revolutions"]:.6g} revolutions flown'
    if spec.angular_range == 'free':
        guess = getattr(spec, 'revolutions', None)
        flown += ' (free range' + ('' if guess is None else f', guess {guess:g}') + ')'
    state = '' if summary.get('converged') else f' (not converged: {summary.get("status")})'
    parts = [f'lowthrust solution {spec.name}: {spec.problem}{state}', flown]
    if summary.get('time_of_flight_days') is not None:
        parts.append(f'time of flight {summary["time_of_flight_days"]:.6f} days')
    if summary.get('final_true_longitude_deg') is not None:  # absent from older summaries
        parts.append(f'arrival true longitude {summary["final_true_longitude_deg"] % 360.0:.6f}'
                     ' deg')
    return ', '.join(parts)


def _header(ndm, spec, summary, now):
    return ndm.OdmHeader(
        comment=[solution_comment(spec, summary),
                 f'Central body GM {spec.mu_km3_s2!r} km**3/s**2'],
        creation_date=now.strftime('%Y-%m-%dT%H:%M:%S'), originator=ORIGINATOR)


def _samples(profile):
    """Return the times [s], positions [km] and velocities [km/s] of the profile as arrays."""
    import numpy as np
    return (np.asarray(profile['time_s'], dtype=float),
            np.column_stack([profile['x_m'], profile['y_m'], profile['z_m']]) / 1e3,
            np.column_stack([profile['vx_m_s'], profile['vy_m_s'], profile['vz_m_s']]) / 1e3)


def oem_message(spec, summary, profile, epoch, now):
    """Build the OEM of a solution (the arguments of `message_texts`); return the Oem."""
    import ccsds_ndm as ndm
    import numpy as np
    time_s, position, velocity = _samples(profile)
    epochs = [format_epoch(epoch, t) for t in time_s.tolist()]
    metadata = ndm.OemMetadata(
        comment=[FRAME_COMMENT, EPOCH_COMMENT], object_name=spec.name, object_id='UNKNOWN',
        center_name=center_name(spec), ref_frame=REF_FRAME, time_system=TIME_SYSTEM,
        start_time=epochs[0], stop_time=epochs[-1])
    data = ndm.OemData.from_numpy(epochs, np.hstack([position, velocity]))
    return ndm.Oem(_header(ndm, spec, summary, now), [ndm.OemSegment(metadata, data)])


def thrust_windows(summary, time_s):
    """
    Return the (start, end) times [s since departure] of the maneuver blocks.

    The thrust arcs of a constant-thrust summary (`Solution.thrust_arcs`), else one window,
    the whole transfer.
    """
    arcs = summary.get('thrust_arcs')
    if arcs is None:
        return [(float(time_s[0]), float(time_s[-1]))]
    return [(arc['start_time_days'] * 86400.0, arc['end_time_days'] * 86400.0) for arc in arcs]


def maneuver_rows(profile, start_s, end_s, constant_thrust_n=None):
    """
    Return the OCM maneuver lines of one thrust window as rows of numbers (MAN_COMPOSITION).

    The lines start at `start_s` and at every sample of profile.csv inside the window; each
    lasts to the next line (the last one to `end_s`), with the sampled acceleration and
    DELTA_MASS the mass change to the next line. Power-limited: the acceleration and the
    mass at `start_s` are interpolated. Constant thrust (the window is a thrust arc, a
    coast on each side): the mass at a switch is the coast's, the last sample before the
    arc and the first after, and the acceleration at the start T/m along the direction
    interpolated there.

    :return: (n, 6) array of TIME_RELATIVE, MAN_DURA, DELTA_MASS, ACC_X, ACC_Y, ACC_Z (the
        ACC_INTERP column, ON, is added when the lines are written).
    """
    import numpy as np
    time_s, mass_kg = profile['time_s'], profile['mass_kg']
    accel = np.column_stack([profile['accel_r_m_s2'], profile['accel_t_m_s2'],
                             profile['accel_n_m_s2']])
    inside = np.flatnonzero((time_s > start_s) & (time_s < end_s))
    times = np.concatenate([[start_s], time_s[inside], [end_s]])
    if constant_thrust_n is None:
        mass = np.interp(times, time_s, mass_kg)
        first = np.array([np.interp(start_s, time_s, a) for a in accel.T])
    else:
        before = max(np.searchsorted(time_s, start_s, side='right') - 1, 0)
        after = min(np.searchsorted(time_s, end_s, side='left'), len(time_s) - 1)
        mass = np.concatenate([[mass_kg[before]], mass_kg[inside], [mass_kg[after]]])
        direction = accel / np.linalg.norm(accel, axis=1)[:, None]
        first = np.array([np.interp(start_s, time_s, d) for d in direction.T])
        first *= constant_thrust_n / mass[0] / np.linalg.norm(first)
    values = np.vstack([first, accel[inside]]) / 1e3
    return np.column_stack([times[:-1], np.diff(times), np.diff(mass), values])


def ocm_message(spec, summary, profile, epoch, now):
    """Build the OCM of a solution (the arguments of `message_texts`); return the Ocm."""
    import ccsds_ndm as ndm
    time_s, position, velocity = _samples(profile)
    traj_lines = [ndm.TrajLine(epoch=repr(t), values=[*r, *v])
                  for t, r, v in zip(time_s.tolist(), position.tolist(), velocity.tolist())]
    traj = ndm.OcmTrajState(
        comment=[FRAME_COMMENT], traj_id='TRAJ_1', traj_basis='PREDICTED',
        center_name=center_name(spec), traj_ref_frame=REF_FRAME, traj_type='CARTPV',
        traj_units='[km,km,km,km/s,km/s,km/s]', traj_lines=traj_lines)
    constant_thrust = 'thrust_arcs' in summary
    thrust_n = spec.spacecraft.thrust_n if constant_thrust else None
    maneuvers = []
    for number, (start, end) in enumerate(thrust_windows(summary, time_s), 1):
        lines = [ndm.ManLine(epoch=repr(row[0]), values=[repr(v) for v in row[1:]] + ['ON'])
                 for row in maneuver_rows(profile, start, end, thrust_n).tolist()]
        maneuvers.append(ndm.OcmManeuverParameters(
            comment=[MAN_COMMENT], man_id=f'ARC_{number:03d}' if constant_thrust else 'THRUST',
            man_basis='CANDIDATE', man_device_id='THRUSTER', man_ref_frame='RTN',
            dc_type='CONTINUOUS', man_composition=MAN_COMPOSITION, man_lines=lines))
    data = ndm.OcmData()
    data.traj = [traj]
    data.phys = ndm.OcmPhysicalDescription(initial_wet_mass=spec.spacecraft.mass_kg,
                                           max_thrust=thrust_n)
    data.man = maneuvers
    metadata = ndm.OcmMetadata(
        comment=[EPOCH_COMMENT], object_name=spec.name, time_system=TIME_SYSTEM,
        epoch_tzero=format_epoch(epoch), start_time=format_epoch(epoch, time_s[0]),
        stop_time=format_epoch(epoch, time_s[-1]))
    return ndm.Ocm(_header(ndm, spec, summary, now), ndm.OcmSegment(metadata, data))


def message_texts(spec, summary, profile, epoch=DEFAULT_EPOCH, now=None):
    """
    Return [(file name, text)] of the CCSDS messages, in the order of `file_names.CCSDS_FILES`.

    Each message is validated by ccsds-ndm-py before it is formatted, formatted by it with
    its own checks, and each text parsed back by it (`read_text`).

    :param spec: the TransferSpec.
    :param summary: `Solution.summary()` (summary.json): what the header says, thrust arcs.
    :param profile: the columns of profile.csv (a dict or a `storage.Table`).
    :param epoch: departure epoch (datetime, TT).
    :param now: creation date (default: the current UTC time).
    :raise MessageError: when the library finds a message invalid.
    """
    import ccsds_ndm as ndm
    now = now or datetime.datetime.now(datetime.timezone.utc)
    messages = {'oem': oem_message(spec, summary, profile, epoch, now),
                'ocm': ocm_message(spec, summary, profile, epoch, now)}
    for kind, message in messages.items():
        problems = message.validate()
        if problems:
            raise MessageError(f'{kind.upper()} of {spec.name}: ' + '; '.join(problems))
    texts = []
    for name, kind, form in file_names.CCSDS_FILES:
        try:
            text = messages[kind].to_str(form, validate=True)
        except (ValueError, ndm.NdmError) as error:
            raise MessageError(f'{name}: {error}') from None
        read_text(text, name)
        texts.append((name, text))
    return texts


def read_text(text, name='message'):
    """
    Parse a message (KVN or XML) with ccsds-ndm-py; return its object (an Oem or an Ocm).

    :raise MessageError: when the library cannot read it.
    """
    import ccsds_ndm as ndm
    try:
        return ndm.from_str(text)
    except (ValueError, ndm.NdmError) as error:
        raise MessageError(f'{name}: {error}') from None


def read_message(path):
    """Read an OEM or OCM file (KVN or XML) with ccsds-ndm-py; return its object."""
    import ccsds_ndm as ndm
    return ndm.from_file(str(path))
