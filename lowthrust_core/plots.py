"""
Figures of a solution directory, drawn with matplotlib's Agg backend (no display needed).

`plot_directory(directory)` reads the files of `storage.save` and writes PNGs next to them:

- `control.png` (a): throttle (constant thrust) or thrust acceleration (power-limited),
  pitch and yaw [deg] against revolutions, the eclipses of a transfer with a shadow in grey;
- `apsides.png` (b): perigee and apogee radii and semi-major axis [km] against revolutions,
  with the target's;
- `eccentricity_inclination.png` (c): eccentricity and inclination [deg] against revolutions;
- `switching.png` (d, constant thrust only): the switching function S against the
  regularised variable s (switching.csv, uniform in s) and against K (profile.csv, eclipses
  in grey);
- `projections.png` (e): the trajectory projected on the equatorial plane (x, y) and the two
  meridian planes (x, z) and (y, z), thrust arcs solid and coasts dashed, with the central
  body and the target orbit to scale.

`plot_sweep(csv_path)` draws the figure of a sweep (`sweep.run_sweep`): final mass and flight
time against the swept parameter, failed members as red lines; for a sweep of the fixed
flight time, propellant and thrust arcs against it, the minimum-time transfer marked.

Only `matplotlib.figure.Figure` is used (never pyplot), so plotting changes no global state
and needs no display; every file is written to a temporary name and renamed into place.
"""

import math
import pathlib

from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from matplotlib.ticker import StrMethodFormatter
import numpy as np

from . import atomic, elements, storage, sweep, sweep_files

DPI = 110
"""Resolution of the PNG files [dots per inch]; figures are 10-13 inches wide."""
FONT_SIZE = 10
"""Font size of labels and ticks [pt]."""
THRUST_ON = 0.5
"""Throttle above which a sample counts as thrusting (the throttle is bang-bang)."""
TARGET_SAMPLES = 721
"""Points of the drawn target orbit."""
ZOOM_ABOVE_REVOLUTIONS = 30
"""Figure (a) of transfers longer than this gets zoom columns on the first and last orbits."""
ZOOM_REVOLUTIONS = 2.0
"""Width of each zoom column of figure (a) [revolutions]."""
MAX_DRAWN_REVOLUTIONS = 40
"""Figure (e) draws every n-th revolution so that at most about this many are drawn."""

FIGURES = ('control', 'apsides', 'eccentricity_inclination', 'switching', 'projections')
"""Base names of the PNG files, in the order (a) to (e)."""

THRUST_COLOR = 'tab:red'
COAST_COLOR = 'tab:blue'
TARGET_COLOR = 'tab:green'
FAILED_COLOR = 'tab:red'
FASTEST_COLOR = 'black'
ECLIPSE_COLOR = 'tab:gray'
ECLIPSE_NOTE = "grey: in the Earth's shadow (nu < 1/2, profile.csv column shadow)"
"""Title note of the panels that shade the eclipses."""


def figure_title(saved):
    """
    Return the first title line of a solution's figures: what was flown, from its summary.

    Name, problem, the revolutions flown (`summary['revolutions']`: the optimised range of a
    free one, then the guess it started from) and the time of flight; of a failed solve, its
    status and what it did not reach.
    """
    spec, summary = saved.spec, saved.summary
    free = ''
    if spec.angular_range == 'free':
        guess = getattr(spec, 'revolutions', None)
        free = ' (free range' + ('' if guess is None else f', guess {guess:g}') + ')'
    revolutions, days = summary.get('revolutions'), summary.get('time_of_flight_days')
    flown = ('revolutions not reached' if revolutions is None
             else f'{revolutions:.6g} revolutions flown')
    time = 'time of flight not reached' if days is None else f'{days:.2f} days'
    state = '' if summary.get('converged') else f' (not converged: {summary.get("status")})'
    return f'{spec.name}: {spec.problem}{state}, {flown}{free}, {time}'


def flown_revolutions(saved):
    """Return the revolutions of the saved transfer, from its profile (the range flown)."""
    return float(saved.profile.revolutions[-1])


def _new_figure(width, height):
    return Figure(figsize=(width, height), dpi=DPI, layout='constrained')


def _style(axes):
    axes.grid(True, linewidth=0.4, alpha=0.6)
    axes.tick_params(labelsize=FONT_SIZE)


def thrust_mask(saved):
    """Return the boolean thrust-on mask of the profile samples (all True when power-limited)."""
    if not saved.constant_thrust:
        return np.ones(len(saved.profile), dtype=bool)
    return saved.profile.throttle > THRUST_ON


def split_arcs(on, values):
    """
    Split a sampled curve into its thrust and coast parts (NaN elsewhere).

    Each part keeps the sample after its last one, so the solid and dashed pieces join.

    :param on: (n,) thrust-on mask.
    :param values: (n,) or (n, d) samples.
    :return: (thrust, coast), copies of values with NaN outside each part.
    """
    values = np.asarray(values, dtype=float)
    on = np.asarray(on, dtype=bool)
    keep_on = on.copy()
    keep_on[1:] |= on[:-1]
    keep_off = ~on
    keep_off[1:] |= ~on[:-1]
    thrust, coast = values.copy(), values.copy()
    thrust[~keep_on] = np.nan
    coast[~keep_off] = np.nan
    return thrust, coast


def break_wraps(angle_deg, jump_deg=180.0):
    """Return a copy of an angle history [deg] with NaN where it jumps (wraps) by > jump_deg."""
    angle = np.asarray(angle_deg, dtype=float).copy()
    jumps = np.flatnonzero(np.abs(np.diff(angle)) > jump_deg)
    angle[jumps] = np.nan
    return angle


def _write_png(figure, path):
    with atomic.open_atomic(path, 'wb') as stream:
        figure.savefig(stream, format='png', dpi=DPI)
    return pathlib.Path(path)


def pitch_for_display(pitch_deg):
    """
    Wrap pitch angles [deg] to [-90, 270).

    Prograde steering (pitch near 0) and retrograde steering (near 180) are then both
    continuous; the wrap falls on pure inward radial thrust, which optimal transfers avoid.
    """
    return np.mod(np.asarray(pitch_deg, dtype=float) + 90.0, 360.0) - 90.0


def _zoom_windows(revolutions):
    """Revolution windows [(first, last)] of the zoom columns of figure (a) (none if short)."""
    if revolutions <= ZOOM_ABOVE_REVOLUTIONS:
        return []
    return [(0.0, ZOOM_REVOLUTIONS), (revolutions - ZOOM_REVOLUTIONS, revolutions)]


def control_figure(saved):
    """
    Draw figure (a): throttle or thrust acceleration, pitch and yaw against revolutions.

    Long transfers get two zoom columns (the first and the last ZOOM_REVOLUTIONS), where the
    steering law of single revolutions can be read.
    """
    profile = saved.profile
    revs = profile.revolutions
    windows = _zoom_windows(flown_revolutions(saved))
    figure = _new_figure(10 + 2.6 * len(windows), 7.5)
    grid = np.atleast_2d(figure.subplots(
        3, 1 + len(windows), sharey='row', squeeze=False,
        gridspec_kw={'width_ratios': [4.0] + [1.3] * len(windows)}))
    on = thrust_mask(saved)
    dark = eclipse_mask(saved)
    power_limited = not saved.constant_thrust
    if power_limited:
        first_row = profile.acceleration_m_s2 * 1e3
        first_label = 'thrust acceleration [mm/s$^2$]'
        steering_note = ''
    else:
        first_row = profile.throttle
        first_label = 'throttle [-]'
        steering_note = ' (thrust arcs)'
    rows = [(first_row, first_label),
            (pitch_for_display(profile.pitch_deg), f'pitch [deg]{steering_note}'),
            (profile.yaw_deg, f'yaw [deg]{steering_note}')]
    for row, (values, label) in enumerate(rows):
        if row > 0 and not power_limited:
            values = np.where(on, values, np.nan)
        values = values if row == 0 else break_wraps(values)
        for column in range(grid.shape[1]):
            axes = grid[row, column]
            _shade_eclipses(axes, revs, dark)
            axes.plot(revs, values, color=THRUST_COLOR, linewidth=0.6 if column else 0.5)
            if column == 0:
                axes.set_xlim(revs[0], revs[-1])
                axes.set_ylabel(label, fontsize=FONT_SIZE)
            else:
                first, last = windows[column - 1]
                axes.set_xlim(first, last)
                axes.set_xticks(np.arange(first, last + 0.5, 1.0))
                axes.xaxis.set_major_formatter(StrMethodFormatter('{x:g}'))
            if row < 2:
                axes.tick_params(labelbottom=False)
            _style(axes)
    if not power_limited:
        grid[0, 0].set_ylim(-0.05, 1.05)
        thrust_time = np.sum(np.diff(profile.time_s)[on[:-1]]) / profile.time_s[-1]
        grid[0, 0].set_title(f'thrust {thrust_time:.0%} of the time of flight; steering drawn '
                             f'on thrust arcs only{_eclipse_note(dark)}',
                             fontsize=FONT_SIZE)
    elif dark is not None:
        grid[0, 0].set_title(ECLIPSE_NOTE, fontsize=FONT_SIZE)
    for column, (first, last) in enumerate(windows, start=1):
        grid[0, column].set_title(f'revolutions {first:g} to {last:g}', fontsize=FONT_SIZE)
        grid[2, column].set_xlabel('revolutions', fontsize=FONT_SIZE)
    grid[2, 0].set_xlabel('revolutions since departure (K - K$_0$) / 2$\\pi$',
                          fontsize=FONT_SIZE)
    grid[1, 0].set_title('pitch: in the orbit plane from the transverse axis toward the radial '
                         'one, in [-90, 270); yaw: toward the orbit normal',
                         fontsize=FONT_SIZE)
    figure.suptitle(figure_title(saved) + ': control', fontsize=FONT_SIZE + 2)
    return figure


def _target_radii_km(spec):
    orbit = spec.target_orbit
    a = orbit.semi_major_axis_km
    return a * (1.0 - orbit.eccentricity), a * (1.0 + orbit.eccentricity), a


def apsides_figure(saved):
    """Draw figure (b): perigee and apogee radii, semi-major axis [km] against revolutions."""
    profile, spec = saved.profile, saved.spec
    revs = profile.revolutions
    figure = _new_figure(10, 5.5)
    axes = figure.subplots()
    axes.plot(revs, profile.apogee_radius_m / 1e3, color='tab:purple', linewidth=1.0,
              label='apogee radius')
    axes.plot(revs, profile.a_m / 1e3, color='black', linewidth=1.0,
              label='semi-major axis')
    axes.plot(revs, profile.perigee_radius_m / 1e3, color='tab:orange', linewidth=1.0,
              label='perigee radius')
    perigee, apogee, a = _target_radii_km(spec)
    targets = sorted({round(value, 6) for value in (perigee, apogee, a)})
    for value in targets:
        axes.axhline(value, color=TARGET_COLOR, linestyle='--', linewidth=1.0)
    axes.plot([], [], color=TARGET_COLOR, linestyle='--',
              label='target ' + ' / '.join(f'{v:,.0f}' for v in targets) + ' km')
    axes.axhline(spec.body_radius_km, color='gray', linestyle=':', linewidth=1.0,
                 label=f'central body radius {spec.body_radius_km:,.0f} km')
    axes.set_xlabel('revolutions since departure', fontsize=FONT_SIZE)
    axes.set_ylabel('radius [km]', fontsize=FONT_SIZE)
    axes.yaxis.set_major_formatter(StrMethodFormatter('{x:,.0f}'))
    axes.set_xlim(revs[0], revs[-1])
    axes.set_ylim(0.0, None)
    axes.legend(fontsize=FONT_SIZE, loc='best', framealpha=0.9)
    _style(axes)
    figure.suptitle(figure_title(saved) + ': apsides and semi-major axis (osculating)',
                    fontsize=FONT_SIZE + 2)
    return figure


def eccentricity_inclination_figure(saved):
    """Draw figure (c): eccentricity and inclination [deg] against revolutions."""
    profile, spec = saved.profile, saved.spec
    revs = profile.revolutions
    figure = _new_figure(10, 6)
    top, bottom = figure.subplots(2, 1, sharex=True)
    top.plot(revs, profile.e, color='tab:purple', linewidth=1.0, label='osculating')
    top.axhline(spec.target_orbit.eccentricity, color=TARGET_COLOR, linestyle='--',
                linewidth=1.0, label=f'target {spec.target_orbit.eccentricity:g}')
    top.set_ylabel('eccentricity [-]', fontsize=FONT_SIZE)
    bottom.plot(revs, profile.i_deg, color='tab:brown', linewidth=1.0, label='osculating')
    bottom.axhline(spec.target_orbit.inclination_deg, color=TARGET_COLOR, linestyle='--',
                   linewidth=1.0, label=f'target {spec.target_orbit.inclination_deg:g} deg')
    bottom.set_ylabel('inclination [deg]', fontsize=FONT_SIZE)
    bottom.set_xlabel('revolutions since departure', fontsize=FONT_SIZE)
    bottom.set_xlim(revs[0], revs[-1])
    for axes in (top, bottom):
        axes.set_ylim(bottom=min(0.0, axes.get_ylim()[0]))
        axes.legend(fontsize=FONT_SIZE, loc='upper right', framealpha=0.9)
        _style(axes)
    figure.suptitle(figure_title(saved) + ': eccentricity and inclination',
                    fontsize=FONT_SIZE + 2)
    return figure


def true_spans(mask):
    """Return [(first, last)] sample indices of the runs of True in a boolean mask."""
    mask = np.asarray(mask, dtype=bool)
    edges = np.flatnonzero(np.diff(mask.astype(int)))
    starts = ([0] if mask[0] else []) + [i + 1 for i in edges if mask[i + 1]]
    ends = [i for i in edges if mask[i]] + ([len(mask) - 1] if mask[-1] else [])
    return list(zip(starts, ends))


def _shade_thrust(axes, x, on):
    """Shade the spans of x where `on` (the thrust arcs) on an axes."""
    for start, end in true_spans(on):
        axes.axvspan(x[start], x[end], color=THRUST_COLOR, alpha=0.12, linewidth=0)


def eclipse_mask(saved):
    """Return the in-shadow mask (nu < 1/2) of the profile samples, None without a shadow."""
    if 'shadow' not in saved.profile:
        return None
    return np.asarray(saved.profile.shadow) < 0.5


def _eclipse_note(dark):
    """Return '; ' and ECLIPSE_NOTE for a profile with a shadow (`dark` not None), else ''."""
    return '' if dark is None else '; ' + ECLIPSE_NOTE


def _shade_eclipses(axes, x, dark):
    """Shade the spans of x in the Earth's shadow (`dark`, or nothing when None) in grey."""
    for start, end in ([] if dark is None else true_spans(dark)):
        axes.axvspan(x[start], x[end], color=ECLIPSE_COLOR, alpha=0.35, linewidth=0)


def switching_figure(saved):
    """Draw figure (d): switching function S against s and K (constant thrust), else None."""
    if not saved.constant_thrust:
        return None
    profile = saved.profile
    column = storage.SWITCHING_COLUMN
    panels = 2 if saved.switching is not None else 1
    figure = _new_figure(10, 3.3 * panels + 0.8)
    axes_list = np.atleast_1d(figure.subplots(panels, 1))
    if saved.switching is not None:
        table = saved.switching
        axes = axes_list[0]
        axes.plot(table.s_canonical, table[column], color='black', linewidth=0.8)
        _shade_thrust(axes, table.s_canonical, table.throttle > THRUST_ON)
        axes.set_xlabel('regularised variable s [-] (dK/ds = sqrt(S$^2$ + $\\epsilon_S$), '
                        's = 0 at departure)', fontsize=FONT_SIZE)
        axes.set_ylabel('S [TU/DU]', fontsize=FONT_SIZE)
        axes.set_xlim(table.s_canonical[0], table.s_canonical[-1])
        axes.set_title(f'S against s: {len(table)} samples uniform in s from the dense output '
                       f'of the extremal (switching.csv); thrust arcs shaded',
                       fontsize=FONT_SIZE)
    axes = axes_list[-1]
    revs = profile.revolutions
    axes.plot(revs, profile[column], color='black', linewidth=0.8)
    _shade_thrust(axes, revs, thrust_mask(saved))
    dark = eclipse_mask(saved)
    _shade_eclipses(axes, revs, dark)
    axes.set_xlabel('revolutions since departure (K - K$_0$) / 2$\\pi$', fontsize=FONT_SIZE)
    axes.set_ylabel('S [TU/DU]', fontsize=FONT_SIZE)
    axes.set_xlim(revs[0], revs[-1])
    note = ('minimum time: full thrust throughout, no regularised variable'
            if saved.switching is None else 'profile.csv, uniform in K')
    axes.set_title(f'S against K ({note}); thrust where S > 0'
                   f'{_eclipse_note(dark)}', fontsize=FONT_SIZE)
    for axes in axes_list:
        axes.axhline(0.0, color='gray', linewidth=0.8)
        _style(axes)
    figure.suptitle(figure_title(saved) + ': switching function S (canonical units)',
                    fontsize=FONT_SIZE + 2)
    return figure


def target_orbit_m(spec):
    """Return (n, 3) inertial positions [m] around the target orbit (TARGET_SAMPLES points)."""
    orbit = spec.target_orbit
    units = spec.units
    nu = np.linspace(0.0, 2.0 * math.pi, TARGET_SAMPLES)
    raan, argp = math.radians(orbit.raan_deg), math.radians(orbit.arg_perigee_deg)
    mee = elements.classical_to_mee(orbit.semi_major_axis_km * 1e3 / units.length_m,
                                    orbit.eccentricity, math.radians(orbit.inclination_deg),
                                    raan, argp, 0.0)
    rows = [np.full(len(nu), value) for value in mee[:5]] + [mee[5] + nu]
    position, _ = elements.mee_to_cartesian(rows, 1.0)
    return np.asarray(position).T * units.length_m


PROJECTIONS = (('equatorial plane', 0, 1, 'x', 'y'),
               ('meridian plane (x, z)', 0, 2, 'x', 'z'),
               ('meridian plane (y, z)', 1, 2, 'y', 'z'))
"""(title, first axis, second axis, labels) of the three projections of figure (e)."""


def revolution_stride(revolutions, total):
    """
    Choose which revolutions figure (e) draws: every n-th, and the last one.

    :param revolutions: (n,) revolutions since departure of the samples.
    :param total: revolutions of the transfer.
    :return: (stride n, (n,) mask of the samples drawn).
    """
    stride = max(1, int(math.ceil(total / MAX_DRAWN_REVOLUTIONS)))
    index = np.floor(np.asarray(revolutions) + 1e-9).astype(int)
    drawn = (index % stride == 0) | (revolutions >= total - 1.0)
    drawn[1:] |= drawn[:-1]  # close each drawn revolution with the next sample
    return stride, drawn


def _ordinal(number):
    suffix = 'th' if 10 <= number % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(
        number % 10, 'th')
    return f'{number}{suffix}'


def projections_figure(saved):
    """
    Draw figure (e): the trajectory projected on the equatorial and two meridian planes.

    The equatorial plane is drawn large on the left, the meridian planes (x, z) and (y, z)
    on the right, each with equal scales on both axes (the out-of-plane axis cropped).
    """
    profile, spec = saved.profile, saved.spec
    position = profile.position_m / 1e6
    on = thrust_mask(saved)
    thrust, coast = split_arcs(on, position)
    revolutions = flown_revolutions(saved)
    stride, drawn = revolution_stride(profile.revolutions, revolutions)
    thrust[~drawn], coast[~drawn] = np.nan, np.nan
    target = target_orbit_m(spec) / 1e6
    width = 0.6 if stride == 1 and revolutions <= 20 else 0.35
    body = spec.body_radius_km / 1e3
    reach = 1.05 * max(np.max(np.abs(position[:, :2])), np.max(np.abs(target[:, :2])))
    height = 1.15 * max(np.max(np.abs(position[:, 2])), np.max(np.abs(target[:, 2])), body)
    figure = _new_figure(13, 7.2)
    layout = figure.subplot_mosaic([['xy', 'xz'], ['xy', 'yz']], width_ratios=[1.0, 1.25])
    for key, (title, i, j, first, second) in zip(('xy', 'xz', 'yz'), PROJECTIONS):
        axes = layout[key]
        axes.add_patch(_body_disc(body))
        if saved.constant_thrust:
            axes.plot(coast[:, i], coast[:, j], color=COAST_COLOR, linewidth=width,
                      linestyle='--')
        axes.plot(thrust[:, i], thrust[:, j], color=THRUST_COLOR, linewidth=width)
        axes.plot(target[:, i], target[:, j], color=TARGET_COLOR, linewidth=1.5)
        axes.plot(position[0, i], position[0, j], 'o', color='black', markersize=5)
        axes.plot(position[-1, i], position[-1, j], 's', color='black', markersize=5)
        axes.set_xlim(-reach, reach)
        axes.set_ylim(-reach, reach) if key == 'xy' else axes.set_ylim(-height, height)
        axes.set_aspect('equal')
        axes.set_xlabel(f'{first} [10$^3$ km]', fontsize=FONT_SIZE)
        axes.set_ylabel(f'{second} [10$^3$ km]', fontsize=FONT_SIZE)
        axes.set_title(title, fontsize=FONT_SIZE)
        _style(axes)
    handles = [Line2D([], [], color=THRUST_COLOR, linewidth=1.5)]
    labels = ['thrust']
    if saved.constant_thrust:
        handles.append(Line2D([], [], color=COAST_COLOR, linewidth=1.5, linestyle='--'))
        labels.append('coast')
    handles += [Line2D([], [], color=TARGET_COLOR, linewidth=1.5),
                Line2D([], [], marker='o', color='black', linestyle='none'),
                Line2D([], [], marker='s', color='black', linestyle='none'),
                _body_disc(body)]
    labels += ['target orbit', 'departure', 'arrival',
               f'central body ({spec.body_radius_km:,.0f} km)']
    figure.legend(handles, labels, loc='outside lower center', ncol=len(labels),
                  fontsize=FONT_SIZE)
    kind = ('continuous thrust (power-limited)' if not saved.constant_thrust
            else 'thrust arcs solid, coasts dashed')
    subset = '' if stride == 1 else f'; every {_ordinal(stride)} revolution and the last drawn'
    figure.suptitle(f'{figure_title(saved)}\ntrajectory in the inertial frame to scale, {kind}'
                    f'{subset}', fontsize=FONT_SIZE + 2)
    return figure


def _body_disc(radius):
    return Circle((0.0, 0.0), radius, facecolor='lightsteelblue', edgecolor='steelblue',
                  linewidth=0.8, zorder=0)


BUILDERS = {'control': control_figure, 'apsides': apsides_figure,
            'eccentricity_inclination': eccentricity_inclination_figure,
            'switching': switching_figure, 'projections': projections_figure}
"""Figure builders by base name (each returns a Figure, or None when not applicable)."""


def plot_saved(saved, directory=None):
    """
    Draw the figures of a SavedSolution into directory (default: its own directory).

    :return: the paths of the PNG files written, in the order of FIGURES.
    """
    directory = pathlib.Path(saved.directory if directory is None else directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name in FIGURES:
        figure = BUILDERS[name](saved)
        if figure is None:
            (directory / f'{name}.png').unlink(missing_ok=True)  # stale, of another problem
            continue
        written.append(_write_png(figure, directory / f'{name}.png'))
    return written


def plot_directory(directory):
    """Read a solution directory (`storage.load`) and write its PNG figures into it."""
    return plot_saved(storage.load(directory))


def plot_sweep(csv_path, png_path=None, family_digest=None, title=None, fastest=None):
    """
    Plot final mass [kg] and flight time [days] against the swept parameter of a sweep CSV.

    A sweep of the fixed flight time is the trade curve: propellant [kg] and the number of
    thrust arcs against the flight time, with the minimum-time transfer it starts from
    marked when known (docs/method.md, "The path in the flight time").

    :param csv_path: the CSV written by `sweep.run_sweep` (the parameter is its first column).
    :param png_path: output PNG (default: the CSV path with suffix .png).
    :param family_digest: plot only rows of this family_hash (default: the first row's).
    :param title: figure title (default: the CSV's stem).
    :param fastest: the minimum-time transfer of a flight-time sweep (`SweepResult.fastest`:
        time_of_flight_days, final_mass_kg), or None.
    :return: the PNG path.
    """
    csv_path = pathlib.Path(csv_path)
    png_path = csv_path.with_suffix('.png') if png_path is None else pathlib.Path(png_path)
    parameter, rows = sweep_files.read_csv(csv_path)
    if family_digest is None and rows:
        family_digest = rows[0]['family_hash']
    rows = sorted((r for r in rows if r['family_hash'] == family_digest),
                  key=lambda r: r[parameter])
    good = [r for r in rows if r['converged'] and r['time_of_flight_days'] is not None]
    bad = [r[parameter] for r in rows if not r['converged']]
    figure = _new_figure(9, 6.5)
    axes = figure.subplots(2, 1, sharex=True)
    timed = parameter == 'time_of_flight_days'
    panels = ((('propellant_kg', 'propellant [kg]'), ('thrust_arcs', 'thrust arcs')) if timed
              else (('final_mass_kg', 'final mass [kg]'),
                    ('time_of_flight_days', 'flight time [days]')))
    for axis, (column, label) in zip(axes, panels):
        pairs = [(r[parameter], r[column]) for r in good if r[column] is not None]
        if pairs:
            axis.plot(*zip(*pairs), '.-', markersize=4, linewidth=0.8)
        for value in bad:
            axis.axvline(value, color=FAILED_COLOR, linewidth=0.8, alpha=0.6)
        axis.set_ylabel(label, fontsize=FONT_SIZE)
        _style(axis)
    if timed and fastest is not None:
        days = fastest['time_of_flight_days']
        propellant = fastest['initial_mass_kg'] - fastest['final_mass_kg']
        axes[0].plot([days], [propellant], 'o', color=FASTEST_COLOR, markersize=6,
                     label=f'minimum time: {days:.2f} days, {propellant:.1f} kg')
        axes[0].legend(fontsize=FONT_SIZE)
        for axis in axes:
            axis.axvline(days, color=FASTEST_COLOR, linewidth=0.8, linestyle='--')
    axes[-1].set_xlabel(sweep.PARAMETERS.get(parameter, (None, parameter))[1],
                        fontsize=FONT_SIZE)
    failed = f', {len(bad)} failed (red)' if bad else ''
    axes[0].set_title(f'{title or csv_path.stem}: {len(good)} members{failed}',
                      fontsize=FONT_SIZE + 1)
    return _write_png(figure, png_path)
