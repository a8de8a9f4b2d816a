"""
``ros2 run backhoe_bag metrics <bag>``: a teleoperation session's figures from its bag.

Tip vs the teleop's target and vs the operator's intent (haptic_player's
backhoe/operator/intent; RMS, max), cycle time, how near the tip came to each of the
report's digging cycle's waypoints (when the bag has the intent), the force fed back
(peak, mean, share at the device's limit, in the soil and over all), the passivity
observer's minimum (the teleop's /diagnostics), the soil moved (the simulator's
backhoe/sim/bucket_load).  The tip is the simulator's (backhoe/sim/bucket/state),
else the kinematics node's joints through the forward kinematics (a real machine's
bag); in the soil: the simulator's soil force is non-zero, else the tip is below
``--ground``.  ``--grade HEIGHT SLOPE`` (m, rad): the cut's floor against that design
grade, over-dig and under-dig.  A session through ``backhoe_teleop link`` (its default
topics): each direction's one-way delay and the share it lost, from the messages'
times in the bag on its two sides.  With the simulator's soil force: what the stylus
gave besides it above 3 Hz, and the soil force error (felt_figures).  The loop's streams
(the stylus' poses, the force fed back, the cylinders' states and commands) while the
teleop drove (the span of its targets): each one's rate and the gaps between its
messages as the recorder had them (cadence; p99 and max).  Printed, and written as JSON
(``--json``, default <bag>/../<bag>.metrics.json).
The figures are :func:`backhoe_teleop.metrics.session_metrics`'s and
:func:`~backhoe_teleop.metrics.felt_figures`'.
"""
from __future__ import annotations

import argparse
from array import array
import json
from pathlib import Path
import sys

import backhoe_kinematics as bk
from backhoe_kinematics.trajectory import digging_cycle
from backhoe_ros.names import (BUCKET_LOAD, CYLINDER_COMMAND, CYLINDER_STATE, DIAGNOSTICS,
                               FORCE_FEEDBACK, HAPTIC_POSE, JOINT_STATES, MACHINE_SIDE,
                               OPERATOR_INTENT, SIM_BUCKET_STATE, STATUS_TELEOP, TELEOP_SOIL,
                               TELEOP_TARGET)
from backhoe_teleop import load_teleop_params
from backhoe_teleop.metrics import (cadence, felt_figures, format_metrics, link_figures,
                                    session_metrics, soil_contact)
import numpy as np

from .errors import BagError
from .plot import add_grade_argument, parsed_grade
from .reader import topic_messages, typed_reader

TIP, TARGET = SIM_BUCKET_STATE.root, TELEOP_TARGET.root
FORCE, RENDERED = FORCE_FEEDBACK.root, TELEOP_SOIL.root
JOINTS, DIAG = JOINT_STATES.root, DIAGNOSTICS.name
LOAD = BUCKET_LOAD.root
INTENT = OPERATOR_INTENT.root
# A link's two sides (ros2 run backhoe_teleop link, its default topics and namespaces):
# direction -> (the topic it takes, the topic it gives).
LINKS = {'to_operator': (CYLINDER_STATE.under(MACHINE_SIDE), CYLINDER_STATE.root),
         'to_machine': (CYLINDER_COMMAND.root, CYLINDER_COMMAND.under(MACHINE_SIDE))}
# The loop's streams, whose cadence the figures give (the operator's side of a link).
LOOP = (HAPTIC_POSE.root, FORCE, CYLINDER_STATE.root, CYLINDER_COMMAND.root)


def _stamp(m) -> float:
    return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec


def read_series(bag: Path) -> dict:
    """
    Stream the bag once: name -> (times s, values (n, k)) of the figures' inputs.

    tip, soil (force on the bucket) and target (n, 3); force (n, 3) and rendered (n, 3: its
    soil's part); joints (n, 4, rad); energy (n, 1, J); load (n, 2: m^3 dumped, dumps);
    intent (n, 3).  arrivals: topic -> when the bag had each message (s) of LOOP's
    streams and of the targets.
    """
    widths = {'tip': 3, 'soil': 3, 'target': 3, 'force': 3, 'rendered': 3, 'joints': 4,
              'energy': 1, 'load': 2, 'intent': 3}
    sides = {topic for ends in LINKS.values() for topic in ends}
    widths.update(dict.fromkeys(sides, 1))  # (stamp, the time the bag has it)
    cols = {k: array('d') for k in widths}
    arrivals = {t: array('d') for t in (*LOOP, TARGET)}
    with typed_reader(bag) as reader:
        has_link = any(c.topic == LINKS['to_operator'][0] for c in reader.connections)
        decoded = {TIP, TARGET, FORCE, RENDERED, JOINTS, DIAG, LOAD, INTENT,
                   *(sides if has_link else ())}
        for conn, time_ns, raw in topic_messages(reader, tuple(decoded | set(arrivals))):
            if conn.topic in arrivals:
                arrivals[conn.topic].append(time_ns * 1e-9)
            if conn.topic not in decoded:  # its times only
                continue
            m = reader.deserialize(raw, conn.msgtype)
            if conn.topic in sides:
                cols[conn.topic].extend((_stamp(m), time_ns * 1e-9))
            elif conn.topic == TIP:
                p, f = m.tip_position, m.tip_force
                cols['tip'].extend((_stamp(m), p.x, p.y, p.z))
                # tip_force is the bucket's push; the soil's force on it is its opposite.
                cols['soil'].extend((_stamp(m), -f.x, -f.y, -f.z))
            elif conn.topic in (TARGET, INTENT):
                p = m.tip_position
                cols['target' if conn.topic == TARGET else 'intent'].extend(
                    (_stamp(m), p.x, p.y, p.z))
            elif conn.topic in (FORCE, RENDERED):
                f = m.wrench.force
                cols['force' if conn.topic == FORCE else 'rendered'].extend(
                    (_stamp(m), f.x, f.y, f.z))
            elif conn.topic == LOAD:
                cols['load'].extend((_stamp(m), m.dumped, m.dumps))
            elif conn.topic == JOINTS and len(m.position) >= 4:
                cols['joints'].extend((_stamp(m), *m.position[:4]))
            elif conn.topic == DIAG:
                for st in m.status:
                    v = {kv.key: kv.value for kv in st.values}
                    if st.name == STATUS_TELEOP and 'passivity_energy_min' in v:
                        cols['energy'].extend((_stamp(m), float(v['passivity_energy_min'])))
    out = {}
    for k, a in cols.items():
        x = (np.frombuffer(a, dtype=float).reshape(-1, widths[k] + 1) if len(a)
             else np.zeros((0, widths[k] + 1)))
        out[k] = (x[:, 0], x[:, 1:])
    out['arrivals'] = {t: np.frombuffer(a, dtype=float) for t, a in arrivals.items()}
    return out


def bag_metrics(bag: Path, teleop: str = 'touch_jd47', ground: float | None = None,
                grade=None) -> dict:
    """Return the session's figures (session_metrics) of a bag."""
    params = load_teleop_params(teleop)
    s = read_series(bag)
    tip = s['tip']
    if not len(tip[0]) and len(s['joints'][0]):  # no simulator: the kinematics' joints
        t, theta = s['joints']
        tip = (t, bk.forward_kinematics(bk.load_geometry(params.geometry), theta)[0])
    if len(s['soil'][0]):
        in_soil = (s['soil'][0], soil_contact(s['soil'][1]))
    elif ground is not None and len(tip[0]):
        in_soil = (tip[0], tip[1][:, 2] < ground)
    else:
        in_soil = None
    energy = (s['energy'][0], s['energy'][1][:, 0]) if len(s['energy'][0]) else None
    # An operator's intent is haptic_player's: it plays the report's digging cycle.
    waypoints = digging_cycle().waypoint_tips() if len(s['intent'][0]) else None
    m = session_metrics(tip if len(tip[0]) else None, s['target'], s['force'],
                        params.max_force, in_soil=in_soil, energy=energy, load=s['load'],
                        intent=s['intent'], waypoints=waypoints, grade=grade)
    # The forces back in the device frame: the bag has them in the driver's axes.
    R = np.asarray(params.device_axes, dtype=float)
    force, rendered = ((t, np.asarray(f) @ R.T) for t, f in (s['force'], s['rendered']))
    m.update(felt_figures(params, force, s['soil'], tip, rendered))
    if len(s[LINKS['to_operator'][0]][0]):  # the session ran through a link
        m['link'] = {way: link_figures(*((s[k][0], s[k][1][:, 0]) for k in ends))
                     for way, ends in LINKS.items()}
    driving = s['arrivals'][TARGET]  # the teleop sends targets while it drives
    window = (driving.min(), driving.max()) if len(driving) else (None, None)
    m['loop'] = {t: cadence(s['arrivals'][t], *window) for t in LOOP}
    return m


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='metrics', description=__doc__.strip().splitlines()[0])
    ap.add_argument('bag', type=Path)
    ap.add_argument('--teleop', default='touch_jd47',
                    help="the teleop parameter file of the session (its device's force limit)")
    ap.add_argument('--ground', type=float, default=None, metavar='Z',
                    help='ground height (m, base frame) for a bag without the simulator')
    ap.add_argument('--json', type=Path, default=None, help='where to write the figures')
    add_grade_argument(ap)
    args = ap.parse_args(argv)
    grade = parsed_grade(ap, args)
    try:
        m = bag_metrics(args.bag, args.teleop, args.ground, grade)
    except (BagError, ValueError) as exc:
        print(f'metrics: {exc}', file=sys.stderr)
        return 1
    print(f'metrics of {args.bag}:')
    print(format_metrics(m))
    path = args.json or args.bag.parent / f'{args.bag.name}.metrics.json'
    path.write_text(json.dumps(m, indent=1))
    print(f'metrics: written to {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
