"""
CCSDS Navigation Data Messages of a solution: the OEM (ephemeris) and the OCM (with thrust).

Written and read with the `ccsds-ndm` library (CCSDS 502.0-B-3, ODM 3.0), never formatted
by hand; the reference with excerpts is docs/files.md ("CCSDS messages").

- `trajectory.oem` (KVN, OEM 3.0): one segment, the Cartesian state of every profile.csv
  row (position km, velocity km/s, as CCSDS wants them).
- `trajectory.ocm.xml` (XML, OCM 3.0; ccsds-ndm 3.1.1 writes an OCM only as XML): the same
  states as a CARTPV trajectory block with times relative to EPOCH_TZERO, the physical block
  (initial wet mass, maximum thrust), and the thrust: one maneuver block per thrust arc of a
  constant-thrust solution (MAN_ID ARC_001, ...), one for the whole transfer otherwise;
  each line is TIME_RELATIVE [s], MAN_DURA [s], DELTA_MASS [kg], ACC_X/Y/Z [km/s**2] in
  the RTN frame, ACC_INTERP ON (interpolate linearly to the next line).

Frame (REF_FRAME EME2000): the positions are in the inertial frame the orbit elements of
the specification are given in; lowthrust models no precession or nutation, so that frame
does not turn. It is EME2000 when the elements are referred to the mean equator and
equinox of J2000.0; elements of the equator and equinox of date differ from it by the
precession since 2000 (about 50 arcsec per year in longitude) and the nutation.

Epochs (TIME_SYSTEM TT): the departure is at `epoch` (default DEFAULT_EPOCH, J2000.0), and
every sample at the departure plus its time since departure in SI seconds (TT is uniform:
no leap seconds), printed to the microsecond.
"""

import datetime

from ccsds_ndm.mapping import NDMFileFormats
from ccsds_ndm.models.ndmxml4 import ndmxml_4_0_0_common_4_0 as common
from ccsds_ndm.models.ndmxml4 import ndmxml_4_0_0_ocm_3_0 as ocm
from ccsds_ndm.models.ndmxml4 import ndmxml_4_0_0_oem_3_0 as oem
from ccsds_ndm.models.ndmxml4.ndmxml_4_0_0_master_4_0 import Ocm, Oem
from ccsds_ndm.ndm_io import NdmIo
import numpy as np

OEM_FILE = 'trajectory.oem'
OCM_FILE = 'trajectory.ocm.xml'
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


def _header(spec, now):
    return common.OdmHeader(comment=[f'lowthrust solution {spec.name}: {spec.problem}, '
                                     f'{spec.revolutions:g} revolutions, central body GM '
                                     f'{spec.mu_km3_s2!r} km**3/s**2'],
                            creation_date=now.strftime('%Y-%m-%dT%H:%M:%S'),
                            originator=ORIGINATOR)


def _samples(profile):
    """Return the times [s], positions [km] and velocities [km/s] of the profile as lists."""
    return (profile['time_s'].tolist(),
            (np.column_stack([profile['x_m'], profile['y_m'], profile['z_m']]) / 1e3).tolist(),
            (np.column_stack([profile['vx_m_s'], profile['vy_m_s'], profile['vz_m_s']])
             / 1e3).tolist())


def oem_message(spec, profile, epoch, now):
    """Build the OEM of a solution (the arguments of `message_texts`); return the Oem."""
    states = [common.StateVectorAccType(
        epoch=format_epoch(epoch, t), x=common.PositionTypeUo(value=r[0]),
        y=common.PositionTypeUo(value=r[1]), z=common.PositionTypeUo(value=r[2]),
        x_dot=common.VelocityTypeUo(value=v[0]), y_dot=common.VelocityTypeUo(value=v[1]),
        z_dot=common.VelocityTypeUo(value=v[2]))
        for t, r, v in zip(*_samples(profile))]
    metadata = oem.OemMetadata(
        comment=[FRAME_COMMENT, EPOCH_COMMENT], object_name=spec.name, object_id='UNKNOWN',
        center_name=center_name(spec), ref_frame=REF_FRAME, time_system=TIME_SYSTEM,
        start_time=states[0].epoch, stop_time=states[-1].epoch)
    return Oem(header=_header(spec, now), body=oem.OemBody(segment=[oem.OemSegment(
        metadata=metadata, data=oem.OemData(state_vector=states))]))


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


def _rtn(profile):
    return np.column_stack([profile['accel_r_m_s2'], profile['accel_t_m_s2'],
                            profile['accel_n_m_s2']])


def maneuver_lines(profile, start_s, end_s, constant_thrust_n=None):
    """
    Return the OCM maneuver lines of one thrust window (see MAN_COMPOSITION).

    The lines start at `start_s` and at every sample of profile.csv inside the window; each
    lasts to the next line (the last one to `end_s`), with the sampled acceleration and
    DELTA_MASS the mass change to the next line. Power-limited: the acceleration and the
    mass at `start_s` are interpolated. Constant thrust (the window is a thrust arc, a
    coast on each side): the mass at a switch is the coast's, the last sample before the
    arc and the first after, and the acceleration at the start T/m along the direction
    interpolated there.
    """
    time_s, mass_kg, accel = profile['time_s'], profile['mass_kg'], _rtn(profile)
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
    rows = np.column_stack([times[:-1], np.diff(times), np.diff(mass), values])
    return [' '.join(map(repr, row)) + ' ON' for row in rows.tolist()]


def ocm_message(spec, summary, profile, epoch, now):
    """Build the OCM of a solution (the arguments of `message_texts`); return the Ocm."""
    time_s = profile['time_s']
    traj_lines = [' '.join(repr(value) for value in [t, *r, *v])
                  for t, r, v in zip(*_samples(profile))]
    traj = ocm.OcmTrajStateType(
        comment=[FRAME_COMMENT], traj_id='TRAJ_1', traj_basis='PREDICTED',
        center_name=center_name(spec), traj_ref_frame=REF_FRAME, traj_type='CARTPV',
        traj_units='[km,km,km,km/s,km/s,km/s]', traj_line=traj_lines)
    constant_thrust = 'thrust_arcs' in summary
    thrust_n = spec.spacecraft.thrust_n if constant_thrust else None
    windows = thrust_windows(summary, time_s)
    maneuvers = []
    for number, (start, end) in enumerate(windows, 1):
        maneuvers.append(ocm.OcmManeuverParametersType(
            comment=[MAN_COMMENT], man_id=f'ARC_{number:03d}' if constant_thrust else 'THRUST',
            man_basis='CANDIDATE', man_device_id='THRUSTER', man_ref_frame='RTN',
            dc_type=ocm.ManDctype.CONTINUOUS, man_composition=MAN_COMPOSITION,
            man_line=maneuver_lines(profile, start, end, thrust_n)))
    phys = ocm.OcmPhysicalDescriptionType(
        initial_wet_mass=common.MassType(value=spec.spacecraft.mass_kg),
        max_thrust=None if thrust_n is None else common.ThrustType(value=thrust_n))
    metadata = ocm.OcmMetadata(
        comment=[EPOCH_COMMENT], object_name=spec.name, time_system=TIME_SYSTEM,
        epoch_tzero=format_epoch(epoch), start_time=format_epoch(epoch, time_s[0]),
        stop_time=format_epoch(epoch, time_s[-1]))
    return Ocm(header=_header(spec, now), body=ocm.OcmBody(segment=ocm.OcmSegment(
        metadata=metadata, data=ocm.OcmData(traj=[traj], phys=phys, man=maneuvers))))


def message_texts(spec, summary, profile, epoch=DEFAULT_EPOCH, now=None):
    """
    Return [(OEM_FILE, KVN text), (OCM_FILE, XML text)] of a solution.

    :param spec: the TransferSpec.
    :param summary: `Solution.summary()` (summary.json), for the thrust arcs.
    :param profile: the columns of profile.csv (a dict or a `storage.Table`).
    :param epoch: departure epoch (datetime, TT).
    :param now: creation date (default: the current UTC time).
    """
    now = now or datetime.datetime.now(datetime.timezone.utc)
    io = NdmIo()
    return [(OEM_FILE, io.to_string(oem_message(spec, profile, epoch, now),
                                    NDMFileFormats.KVN)),
            (OCM_FILE, io.to_string(ocm_message(spec, summary, profile, epoch, now),
                                    NDMFileFormats.XML))]


def read_message(path):
    """Read an OEM or OCM file (KVN or XML) back with ccsds-ndm; return its object tree."""
    return NdmIo().from_path(path)
