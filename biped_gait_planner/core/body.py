"""
The rigid bodies of the shipped robot, read from its URDF (SPEC 15: physics is the contract).

The exact ZMP needs every link's mass, centre of mass and pitch inertia, and the joint limits
the plan is checked against. They are read from ``urdf/biped_sagittal.urdf`` with the standard
library's XML parser, so that the core keeps to numpy and scipy; a test proves the reading
equal to yourdfpy's and the ZMP equal to MuJoCo's inverse dynamics.
"""

from dataclasses import dataclass
import functools
from pathlib import Path
import sys
from typing import Any
import xml.etree.ElementTree as ElementTree

from .errors import ParameterError

URDF_NAME = 'biped_sagittal.urdf'
LINKS = ('pelvis', 'thigh', 'shank', 'foot')
MASS_PARAMETERS = {'pelvis': 'mass.trunk_kg', 'thigh': 'mass.thigh_kg',
                   'shank': 'mass.shank_kg', 'foot': 'mass.foot_kg'}
#: Largest difference accepted between a parameter and the URDF it must equal.
EQUAL_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Link:
    """One rigid link: mass, centre of mass (x, z) in the link frame, inertia about y."""

    name: str
    mass_kg: float
    com_x_m: float
    com_z_m: float
    inertia_yy_kg_m2: float


@dataclass(frozen=True)
class JointLimit:
    """Limits of one revolute joint (URDF ``<limit>``)."""

    name: str
    lower_rad: float
    upper_rad: float
    velocity_rad_s: float
    effort_nm: float


@dataclass(frozen=True)
class BodyModel:
    """
    The planar robot: a trunk (``pelvis``, frame at the hip point) and two equal legs.

    ``thigh_m`` and ``shank_m`` are the URDF's knee and ankle joint offsets; ``links`` the
    trunk and one leg's thigh, shank and foot (the legs are mirror images in y only).
    """

    source: str
    links: tuple
    thigh_m: float
    shank_m: float
    joint_limits: tuple

    @property
    def total_mass_kg(self) -> float:
        """Return the mass of the whole robot (trunk and both legs)."""
        trunk, *leg = self.links
        return trunk.mass_kg + 2.0 * sum(link.mass_kg for link in leg)

    def link(self, name: str) -> Link:
        """Return the link called ``name`` (one of LINKS)."""
        return self.links[LINKS.index(name)]

    def check_params(self, params) -> None:
        """
        Raise ParameterError when a mass or leg parameter differs from this URDF.

        The multibody ZMP is the URDF's; a parameter that disagrees would describe another
        robot than the one the walk is checked for.
        """
        values = params.to_mapping()
        pairs = [(MASS_PARAMETERS[link.name], link.mass_kg, f'the {link.name} mass')
                 for link in self.links]
        pairs += [('leg.thigh_length_m', self.thigh_m, 'the knee joint offset'),
                  ('leg.shank_length_m', self.shank_m, 'the ankle joint offset')]
        for name, urdf_value, what in pairs:
            if abs(values[name] - urdf_value) > EQUAL_TOLERANCE:
                raise ParameterError(name, values[name], f'must equal {what} of the URDF '
                                     f'({urdf_value:g}, {self.source}); the exact ZMP is the '
                                     f"URDF's (zmp.model multibody)")


def _floats(text, count):
    values = [float(v) for v in (text or ' '.join(['0'] * count)).split()]
    if len(values) != count:
        raise ValueError(f'expected {count} numbers, got {text!r}')
    return values


def read_urdf(path) -> BodyModel:
    """
    Read the planar robot of a URDF like ``urdf/biped_sagittal.urdf``.

    Links ``pelvis`` and ``left_thigh``, ``left_shank``, ``left_foot``; joints
    ``left_knee_pitch`` and ``left_ankle_pitch`` give the segment lengths; every revolute
    joint's ``<limit>`` is kept.

    Raises
    ------
    ParameterError
        When the file cannot be read or lacks one of those elements.

    """
    try:
        # Any: a missing element or attribute raises below (AttributeError, TypeError)
        root: Any = ElementTree.parse(path).getroot()
        links = []
        for name in LINKS:
            urdf_name = name if name == 'pelvis' else 'left_' + name
            element = root.find(f"link[@name='{urdf_name}']")
            inertial = element.find('inertial')
            origin = inertial.find('origin')
            xyz = _floats(None if origin is None else origin.get('xyz'), 3)
            inertia = inertial.find('inertia')
            links.append(Link(name, float(inertial.find('mass').get('value')), xyz[0], xyz[2],
                              float(inertia.get('iyy'))))
        joints = {j.get('name'): j for j in root.findall('joint')}

        def offset(joint):
            return -_floats(joints[joint].find('origin').get('xyz'), 3)[2]

        limits = tuple(
            JointLimit(name, float(j.find('limit').get('lower')),
                       float(j.find('limit').get('upper')),
                       float(j.find('limit').get('velocity')),
                       float(j.find('limit').get('effort')))
            for name, j in joints.items() if j.get('type') == 'revolute')
        return BodyModel(source=str(path), links=tuple(links), thigh_m=offset('left_knee_pitch'),
                         shank_m=offset('left_ankle_pitch'), joint_limits=limits)
    except (OSError, ElementTree.ParseError, AttributeError, KeyError, TypeError,
            ValueError) as exc:
        raise ParameterError('urdf', str(path), f'must be a readable URDF of the planar biped '
                             f'({type(exc).__name__}: {exc})') from None


def shipped_urdf_path() -> Path:
    """Return the path of the package's ``urdf/biped_sagittal.urdf`` (source or installed)."""
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / 'urdf' / URDF_NAME,
                  Path(sys.prefix) / 'share' / 'biped_gait_planner' / 'urdf' / URDF_NAME]
    # colcon: <prefix>/lib/pythonX.Y/site-packages/biped_gait_planner/core/body.py
    candidates += [here.parents[i] / 'share' / 'biped_gait_planner' / 'urdf' / URDF_NAME
                   for i in range(4, min(len(here.parents), 7))]
    for path in candidates:
        if path.is_file():
            return path
    raise ParameterError('urdf', URDF_NAME, 'the shipped URDF is not installed (looked in '
                         + ', '.join(str(p.parent) for p in candidates) + ')')


@functools.lru_cache(maxsize=None)
def shipped_body() -> BodyModel:
    """Return the rigid bodies of the shipped URDF (read once)."""
    return read_urdf(shipped_urdf_path())
