"""The bush's mechanics: canes that bend and spring back, clusters that swing on their twigs,
and berries shed by a contact that pulls harder than their pedicels hold.

Canes. A cane is a cantilever from the crown, built as a chain of capsules: its length L in
`n` equal segments l = L / n, a spring joint (two hinges across the cane) at the middle of
each segment, the half segment below the first joint the stump held in the crown. Each joint
is as stiff as the segment it stands for, k = E I / l with I = pi r^4 / 4. With the joints at
the segments' midpoints, a point load F at a = m l from the crown deflects the chain there by
the beam's F a^3 / (3 E I) times (1 - 1 / (4 m^2)): 3% short at m = 3 (beam_deflection_m gives the beam's).
- E (the site's `cane_modulus_gpa`): green cane wood, 1-2 GPa (the canopy issue's figure for
  green blueberry wood); green wood is well below its dry modulus.
- Density (`wood_density_kg_m3`): green wood with its water, 800-1000 kg/m^3.
- Damping (`damping_ratio`): sway tests of trees and branches in the field report 0.03-0.2 of
  critical (Moore and Maguire 2004 review them); each joint is damped at that ratio of the
  mode it would have with everything beyond it rigid (joint_damping).
- A cane's radius sets its stiffness as r^4: the field's canes range 0.7-1.2 of the site's
  radius (sim/field.py), so an old cane is about 8 times a young one's stiffness.
- Canes carry their weight in the shape the field draws (gravcomp): that shape is already the
  one they stand in, loaded.
- A short stiff segment near a thick cane's tip would sway faster than a 2 ms step resolves
  (a 12 mm cane's top half segment of 10 cm: 150 Hz, and MuJoCo's springs are explicit): each
  joint gets the armature (a rotor's inertia, added to the segment's) that keeps its own mode
  at or below MAX_OMEGA_DT / timestep. Deflections under a load are the same; only those fast
  modes are slowed, to 40 Hz, still far above a cane's 1-5 Hz sway.

Clusters. A cluster hangs from its top on a ball joint, its berries rigid spheres on it: it
resists a sideways push at its centroid with CLUSTER_SWAY_N_PER_M and settles at
CLUSTER_SWAY_DAMPING of critical, as the one the gripper bench holds (sim/gripper_physics.py,
where the twig's bending gives the figure).

Shed berries. A berry whose contact force from the arm or the gripper exceeds its detachment
force comes off and drops (collateral loss): its pedicel carries that pull, the berry's own
2 g weigh nothing beside it.
"""

from __future__ import annotations

import math

import numpy as np

BERRY_MASS_KG = 0.002
CLUSTER_SWAY_N_PER_M = 50.0
CLUSTER_SWAY_DAMPING = 0.2  # of critical: a pushed cluster settles within a swing or two


def second_moment(radius_m: float) -> float:
    """Area moment of a round section about a diameter (m^4)."""
    return math.pi * radius_m**4 / 4


def beam_deflection_m(force_n: float, at_m: float, modulus_pa: float, radius_m: float) -> float:
    """A round cantilever's deflection under a point load, where it is applied: F a^3 / (3 E I)."""
    return force_n * at_m**3 / (3 * modulus_pa * second_moment(radius_m))


def cane_joint_stiffness(modulus_pa: float, radius_m: float, segment_m: float) -> float:
    """A cane joint's rotational spring (N m / rad): the bending stiffness of its segment."""
    return modulus_pa * second_moment(radius_m) / segment_m


def joint_damping(stiffness: float, inertia: float, ratio: float) -> float:
    """The damping (N m s / rad) that gives a joint of this stiffness and inertia the ratio."""
    return 2 * ratio * math.sqrt(stiffness * inertia)


MAX_OMEGA_DT = 0.5


def stabilising_armature(stiffness: float, inertia: float, timestep: float) -> float:
    """The inertia to add to a joint so that sqrt(k / J) * timestep <= MAX_OMEGA_DT."""
    return max(0.0, stiffness * (timestep / MAX_OMEGA_DT) ** 2 - inertia)


def chain_inertias(radius_m: float, length_m: float, segments: int, density: float) -> np.ndarray:
    """Each cane joint's moment of inertia about a cross axis, everything beyond it rigid: the
    segments above the joint, as slender rods (the last is a half segment)."""
    seg = length_m / segments
    area = math.pi * radius_m**2
    # joint i at (i + 1/2) seg; above it, the part of segment i over the joint and each one after
    starts = (np.arange(segments) + 0.5) * seg
    out = np.empty(segments)
    for i, s in enumerate(starts):
        pieces = np.r_[s, starts[i + 1 :], length_m]
        lo, hi = pieces[:-1], pieces[1:]
        m = density * area * (hi - lo)
        # a rod from lo to hi about the joint at s: m ((hi - lo)^2 / 12 + (mid - s)^2)
        out[i] = float(np.sum(m * ((hi - lo) ** 2 / 12 + ((lo + hi) / 2 - s) ** 2)))
    return out


def cluster_sway_stiffness(arm_m: float) -> float:
    """The ball joint's spring (N m / rad) that resists a push at the centroid, arm_m from the
    top, with CLUSTER_SWAY_N_PER_M: a push F there turns the cluster by F arm / k, which moves
    the centroid F / CLUSTER_SWAY_N_PER_M."""
    return CLUSTER_SWAY_N_PER_M * max(arm_m, 1e-3) ** 2
