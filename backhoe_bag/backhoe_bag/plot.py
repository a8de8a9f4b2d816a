"""
``ros2 run backhoe_bag plot <bag> [--out DIR] [--geometry jd47] [--grade H S]``: its plots.

The report's plots, as PNG: cylinder lengths with their strokes, joint angles, the
bucket tip path in the side view with the arm at several instants, the ground and the
target path, the cylinder forces with the force fed back to the operator, and the
simulator's terrain at the session's start and end (backhoe/sim/terrain), with a design
grade in the cut's section if one is given.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys

import backhoe_kinematics as bk
from backhoe_kinematics.figure import stick_figure
from backhoe_kinematics.grade import DesignGrade
from backhoe_ros.names import (CYLINDER_COMMAND, CYLINDER_STATE, FORCE_FEEDBACK, JOINT_STATES,
                               SIM_JOINT_STATES, TELEOP_TARGET, TERRAIN)
import numpy as np

from .errors import BagError
from .reader import bag_topics, topic_messages, typed_reader

# Points a plot line holds at most: a long session is thinned to this (every n-th
# message), so plotting an hour's bag takes the memory of a minute's.
MAX_POINTS = 20000


# The topics the plots draw; the others (markers, stylus poses, ...) are not decoded.
PLOTTED = (CYLINDER_STATE.root, CYLINDER_COMMAND.root, FORCE_FEEDBACK.root,
           JOINT_STATES.root, SIM_JOINT_STATES.root, TELEOP_TARGET.root)


def series(bag: Path, topics=None, max_points: int = MAX_POINTS) -> dict:
    """Map topic -> (times s from the bag's start, [decoded messages]), thinned."""
    stride = {t: max(1, -(-n // max_points)) for t, (_, _, n) in bag_topics(bag).items()}
    out, seen = {}, {}
    with typed_reader(bag) as reader:
        t0 = reader.start_time
        for conn, t, raw in topic_messages(reader, topics):
            k = seen[conn.topic] = seen.get(conn.topic, -1) + 1
            if k % stride.get(conn.topic, 1):
                continue
            ts, ms = out.setdefault(conn.topic, ([], []))
            ts.append((t - t0) * 1e-9)
            ms.append(reader.deserialize(raw, conn.msgtype))
    return {k: (np.array(v[0]), v[1]) for k, v in out.items()}


def plot(bag: Path, out: Path, geometry: str = 'jd47', ground: float | None = None,
         grade=None) -> list:
    """
    Draw a bag's figures into out; return the files written.

    cylinders.png (lengths against setpoints and strokes), forces.png (rod forces and
    the force fed back), joints.png, tip_path.png (the tip in the arm's plane against
    the teleop's target, over ``ground`` m if given) and terrain.png (the terrain's
    section before and after, against ``grade``), each when the bag has its topics.
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    geom = bk.load_geometry(geometry)
    s = series(bag, PLOTTED)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if CYLINDER_STATE.root in s:
        written.append(_save(_cylinders(plt, geom, s), out / 'cylinders.png'))
        written.append(_save(_forces(plt, geom, s), out / 'forces.png'))
    joints_topic = (JOINT_STATES.root if JOINT_STATES.root in s
                    else SIM_JOINT_STATES.root)
    if joints_topic in s:
        t, ms = s[joints_topic]
        th = np.array([m.position for m in ms])
        written.append(_save(_joints(plt, t, th), out / 'joints.png'))
        written.append(_save(_tip_path(plt, geom, th, s, ground), out / 'tip_path.png'))
    clouds = terrain_clouds(bag)
    if clouds:
        written.append(plot_terrain(clouds, out / 'terrain.png', grade))
    return written


def _cylinders(plt, geom, s):
    """Return the figure of each cylinder's length against its setpoint and its stroke."""
    t, ms = s[CYLINDER_STATE.root]
    y = np.array([m.length for m in ms])
    fig, axes = plt.subplots(5, 1, sharex=True, figsize=(8, 10))
    for i, ax in enumerate(axes):
        ax.plot(t, y[:, i] * 1000, label='length')
        if CYLINDER_COMMAND.root in s:
            tc, mc = s[CYLINDER_COMMAND.root]
            ax.plot(tc, np.array([m.length for m in mc])[:, i] * 1000, '--', label='setpoint')
        for lim in (geom.cylinders.min_length[i], geom.cylinders.max_length[i]):
            ax.axhline(lim * 1000, color='r', lw=0.8)
        ax.set_ylabel(f'{geom.cylinders.names[i]} mm')
    axes[0].legend(loc='upper right')
    axes[-1].set_xlabel('time (s)')
    fig.suptitle('cylinder lengths and strokes')
    return fig


def _forces(plt, geom, s):
    """Return the figure of the rod forces (kN), and of the force fed back (N) beside."""
    t, ms = s[CYLINDER_STATE.root]
    f = np.array([m.force for m in ms])
    fig, ax = plt.subplots(figsize=(8, 4))
    for i in range(5):
        ax.plot(t, f[:, i] / 1000, label=geom.cylinders.names[i])
    if FORCE_FEEDBACK.root in s:
        th, mh = s[FORCE_FEEDBACK.root]
        ax2 = ax.twinx()
        felt = [np.linalg.norm([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z])
                for m in mh]
        ax2.plot(th, felt, 'k', lw=0.8, label='fed back |F|')
        ax2.set_ylabel('force fed back (N)')
    ax.set_xlabel('time (s)')
    ax.set_ylabel('rod force (kN)')
    ax.legend(loc='upper left')
    ax.set_title('cylinder forces')
    return fig


def _joints(plt, t, th):
    """Return the figure of the joint angles (deg) over time."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, n in enumerate(bk.LINK_NAMES):
        ax.plot(t, np.degrees(th[:, i]), label=n)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('joint angle (deg, report convention)')
    ax.legend()
    ax.set_title('joint angles')
    return fig


def _tip_path(plt, geom, th, s, ground):
    """Return the figure of the tip's path in the arm's plane, a few poses and the target."""
    fig, ax = plt.subplots(figsize=(8, 6))

    def side(points, swing):
        """Signed distance from the swing axis in the arm's plane, and height."""
        return points[..., 0] * np.cos(swing) + points[..., 1] * np.sin(swing), points[..., 2]

    tips = np.array([bk.forward_kinematics(geom, q)[0] for q in th])
    ax.plot(*side(tips, th[:, 0]), 'b', label='bucket tip')
    for k in np.linspace(0, len(th) - 1, 6).astype(int):
        ax.plot(*side(stick_figure(geom, th[k])['joints'], th[k, 0]), 'o-', color='0.5',
                lw=1, ms=3)
    if TELEOP_TARGET.root in s:
        _, mt = s[TELEOP_TARGET.root]
        pts = np.array([[m.tip_position.x, m.tip_position.y, m.tip_position.z] for m in mt])
        ax.plot(np.hypot(pts[:, 0], pts[:, 1]), pts[:, 2], 'g--', label='target')
    if ground is not None:
        ax.axhline(ground, color='brown', label='ground')
    ax.set_aspect('equal')
    ax.set_xlabel('distance from the swing axis (m)')
    ax.set_ylabel('height above the boom pivot (m)')
    ax.legend()
    ax.set_title('bucket tip path, side view')
    return fig


def terrain_clouds(bag: Path) -> list:
    """Return the first and the last terrain clouds of a bag, each (n, 3) m; [] if none."""
    with typed_reader(bag) as reader:
        first = last = None
        for conn, _, raw in topic_messages(reader, (TERRAIN.root,)):
            last = (conn, raw)
            first = first or last
        if first is None:
            return []
        return [_cloud(reader.deserialize(raw, conn.msgtype)) for conn, raw in (first, last)]


def _cloud(msg) -> np.ndarray:
    """x, y, z of a PointCloud2 of float32 x, y, z (what dynamics_sim publishes)."""
    off = {f.name: f.offset for f in msg.fields}
    raw = np.frombuffer(bytes(msg.data), dtype='>f4' if msg.is_bigendian else '<f4')
    rows = raw.reshape(-1, msg.point_step // 4)
    return np.column_stack([rows[:, off[k] // 4] for k in 'xyz']).astype(float)


def _grid(cloud):
    """Return a cloud of cell centres (n, 3) as (x (nx,), y (ny,), heights (nx, ny)), m."""
    x, i = np.unique(np.round(cloud[:, 0], 6), return_inverse=True)
    y, j = np.unique(np.round(cloud[:, 1], 6), return_inverse=True)
    h = np.full((len(x), len(y)), np.nan)
    h[i, j] = cloud[:, 2]
    return x, y, h


def cut_section(x, y, before, after):
    """
    Return the terrain along the cut: (distances r, the line's angle, heights before, after).

    The cut's line runs from the swing axis through the cell cut deepest, at angle (rad,
    from x); heights of the cells it passes every cell's length (the nearest cell), at
    distances r (m) from the swing axis.
    """
    change = np.nan_to_num(after - before)
    i, j = np.unravel_index(np.argmin(change), change.shape)
    res = float(x[1] - x[0])
    angle = np.arctan2(y[j], x[i])
    r = np.arange(0.0, np.hypot(x[-1], y[-1]), res)
    xs, ys = r * np.cos(angle), r * np.sin(angle)
    inside = (xs >= x[0]) & (xs <= x[-1]) & (ys >= y[0]) & (ys <= y[-1])
    ii = np.clip(np.rint((xs[inside] - x[0]) / res).astype(int), 0, len(x) - 1)
    jj = np.clip(np.rint((ys[inside] - y[0]) / res).astype(int), 0, len(y) - 1)
    return r[inside], angle, before[ii, jj], after[ii, jj]


def plot_terrain(clouds, path: Path, grade=None) -> Path:
    """
    Draw the terrain at the end as shaded relief, and the cut's section before and after.

    clouds: the first and the last terrain clouds (n, 3) m.  Left: the end's heights in
    colour, lit from the north-west, with the outline of what was cut (1 cm or more below
    the start) and of what was piled (1 cm or more above it), and the section's line.
    Right: the heights along the cut, from the swing axis through its deepest cell, and
    the design grade there if one is given (a :class:`backhoe_kinematics.grade.DesignGrade`).
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import LightSource, Normalize

    (x, y, before), (_, _, after) = _grid(clouds[0]), _grid(clouds[-1])
    res = float(x[1] - x[0])
    change = after - before
    lo, hi = np.nanmin(after), max(np.nanmax(after), np.nanmin(after) + 1e-3)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={'width_ratios': [1, 1.3]})
    cmap = plt.get_cmap('terrain')
    shade = LightSource(azdeg=315, altdeg=45).shade(
        np.nan_to_num(after, nan=lo).T, cmap=cmap, norm=Normalize(lo, hi), blend_mode='soft',
        vert_exag=1.0, dx=res, dy=res)
    extent = (x[0] - res / 2, x[-1] + res / 2, y[0] - res / 2, y[-1] + res / 2)
    ax.imshow(shade, origin='lower', extent=extent)
    X, Y = np.meshgrid(x, y, indexing='ij')
    if np.nanmin(change) < -0.01:
        ax.contour(X, Y, change, levels=[-0.01], colors='k', linewidths=1.0)
    if np.nanmax(change) > 0.01:
        ax.contour(X, Y, change, levels=[0.01], colors='w', linewidths=1.0, linestyles='--')
    r, angle, h0, h1 = cut_section(x, y, before, after)
    ax.plot(r * np.cos(angle), r * np.sin(angle), 'r:', lw=1.0)
    ax.set_aspect('equal')
    ax.set_xlabel('x (m, base frame)')
    ax.set_ylabel('y (m)')
    ax.set_title('terrain at the end (cut: black, piled: white dashed)')
    fig.colorbar(plt.cm.ScalarMappable(Normalize(lo, hi), cmap), ax=ax,
                 label='height (m, above the boom pivot)', shrink=0.8)
    ax2.plot(r, h0, color='0.5', label='at the start')
    ax2.plot(r, h1, color='brown', label='at the end')
    ax2.fill_between(r, h0, h1, where=h1 < h0, color='tan', alpha=0.5, label='cut')
    if grade is not None:
        ax2.plot(r, grade.height_at(r), 'g--', label='design grade')
    ax2.set_aspect('equal')
    ax2.set_xlabel('distance from the swing axis along the cut (m)')
    ax2.set_ylabel('height (m)')
    ax2.set_title('section along the cut (red dotted line)')
    ax2.legend(loc='best')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def add_grade_argument(ap) -> None:
    """Give an argument parser ``--grade HEIGHT SLOPE``, a design grade."""
    ap.add_argument('--grade', type=float, nargs=2, metavar=('HEIGHT', 'SLOPE'),
                    help='a design grade: its height at the swing axis (m) and its rise '
                         'along the reach (rad)')


def parsed_grade(ap, args):
    """Return the DesignGrade of ``--grade``, None without it; a bad one exits (status 2)."""
    try:
        return DesignGrade.checked(*args.grade) if args.grade else None
    except ValueError as exc:
        ap.error(str(exc))


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog='ros2 run backhoe_bag plot',
                                 description=__doc__.strip().splitlines()[0])
    ap.add_argument('bag', type=Path)
    ap.add_argument('--out', type=Path, help='default: <bag>/plots')
    ap.add_argument('--geometry', default='jd47')
    ap.add_argument('--ground', type=float, help="ground height, m (default: the dynamics file's)")
    add_grade_argument(ap)
    args = ap.parse_args(argv)
    grade = parsed_grade(ap, args)
    ground = args.ground
    if ground is None:
        try:
            from backhoe_dynamics.params import load_dynamics_params

            ground = load_dynamics_params(args.geometry).soil.ground_height
        except Exception:  # no dynamics package or file: draw no ground
            ground = None
    try:
        for p in plot(args.bag, args.out or args.bag / 'plots', args.geometry, ground, grade):
            print(p)
    except BagError as exc:
        print(f'plot: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
