"""
Shared by the parameter-file scripts: units and the YAML writer.

The parameter files are the one place where the report's inch/pound data become SI;
these scripts write them so that every converted number keeps its source beside it.
"""
from __future__ import annotations

import math
from pathlib import Path

IN = 0.0254  # m per inch (exact)
LB = 0.45359237  # kg per pound (exact)
LB_IN2 = LB * IN * IN  # kg m^2 per lb in^2
PSI = 6894.757293168  # Pa per psi
DEG = math.pi / 180.0

PARAMS = Path(__file__).resolve().parents[1] / 'backhoe_kinematics' / 'params'

# The report's appendix (Pro/ENGINEER, pounds and inches, about the COM, ASM_DEF_CSYS).
JD47_MASS_PROPERTIES = {
    'swing': {'mass': 7.4799154e01, 'com': (-7.9450335e00, 3.2953767e00, 6.6521587e-02),
              'inertia': ((2.3229143e03, -5.2539074e02, 5.7118446e01),
                          (-5.2539074e02, 5.2772512e03, 1.0302013e01),
                          (5.7118446e01, 1.0302013e01, 5.3568896e03)),
              'cad': 'BASE ASSEMBLY WITH CYLINDERS'},
    'boom': {'mass': 1.0892037e02, 'com': (-2.6439663e01, 3.1270699e00, 0.0),
             'inertia': ((2.0186501e03, 7.6399946e02, 0.0),
                         (7.6399946e02, 1.5264085e04, 0.0),
                         (0.0, 0.0, 1.6083935e04)),
             'cad': 'BOOM ASSEMBLY WITH CYLINDER'},
    'stick': {'mass': 9.5274297e01, 'com': (-2.3363210e01, 2.8479407e00, 0.0),
              'inertia': ((1.3518286e03, -5.4510614e02, 0.0),
                          (-5.4510614e02, 2.2033641e04, 0.0),
                          (0.0, 0.0, 2.2529499e04)),
              'cad': 'STICK ASSEMBLY WITH CYLINDER'},
    'bucket': {'mass': 6.4423099e01, 'com': (7.7946254e00, 3.3482795e00, -7.3503549e-04),
               'inertia': ((2.0413482e03, -4.5279092e02, 5.9602768e-01),
                           (-4.5279092e02, 6.2054163e03, -9.1988628e-02),
                           (5.9602768e-01, -9.1988628e-02, 5.9272355e03)),
               'cad': 'BUCKET ASSEMBLY WITH CYLINDER'},
}


# The cylinders' sensor_overrange, the same for every machine (no sensor data published).
SENSOR_OVERRANGE_YAML = (
    "  # The length sensors' measuring range reaches this far past each stroke end: a reading\n"
    "  # there is the rod's true length (a rod pressed into its end stop) and is taken as it\n"
    "  # is; the sensor saturates at the range's ends, and a reading beyond is refused.\n"
    '  # Estimate: linear position sensors are ordered with a measuring length a little over\n'
    "  # the stroke (no data of this machine's sensors published).\n"
    '  sensor_overrange: 0.005  # m\n')


def num(x: float) -> str:
    """Write a float as YAML text, enough digits to round-trip."""
    return repr(float(x))


def vec(xs) -> str:
    return '[' + ', '.join(num(x) for x in xs) + ']'


def links_yaml(links: list) -> str:
    """links: list of dicts name, mass (kg), com (m), inertia (3x3 kg m^2), note."""
    out = []
    for lk in links:
        flat = [v for row in lk['inertia'] for v in row]
        out.append(
            f"  - name: {lk['name']}\n"
            f"    # {lk['note']}\n"
            f"    mass: {num(lk['mass'])}  # kg\n"
            f"    com: {vec(lk['com'])}  # m, DH frame {lk['frame']}, from its origin\n"
            f'    inertia: {vec(flat)}  # kg m^2 about the COM, row-major\n'
        )
    return ''.join(out)


def write(name: str, text: str) -> Path:
    path = PARAMS / f'{name}.yaml'
    path.write_text(text)
    return path
