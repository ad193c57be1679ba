# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The mass properties of an imported chain, from the URDF's ``<inertial>`` tags.

Each movable joint of the chain carries the links below it up to the next movable
joint of the chain: its child link, the links fixed to it, and any branch that leaves
the chain there (a branch's own movable joints taken at 0). Their masses are summed and
their centres of mass combined in the joint's DH frame (at q = 0, where the DH chain
is built), which is the robot file's ``inertial: {mass, com}``. Inertia tensors are
not read: gravity needs masses and centres of mass only.
"""

import math
from typing import Dict, Optional, Tuple

import numpy as np

from ..model.description import Inertial


def read_inertial(element, where: str) -> Optional[Tuple[float, np.ndarray]]:
    """
    Return (mass, centre of mass in the link frame) of a ``<link>``, or None.

    A ValueError with a one-line message (without the file name) when the tag is
    malformed.
    """
    node = element.find('inertial')
    if node is None:
        return None
    mass_node = node.find('mass')
    try:
        mass = float(mass_node.get('value')) if mass_node is not None else 0.0
    except (TypeError, ValueError):
        mass = math.nan
    if not math.isfinite(mass) or mass < 0:
        raise ValueError(f'{where}: <inertial><mass value="..."/> must be a non-negative '
                         'number')
    origin = node.find('origin')
    text = origin.get('xyz') if origin is not None else None
    try:
        com = [float(x) for x in text.split()] if text is not None else [0.0, 0.0, 0.0]
    except ValueError:
        com = []
    if len(com) != 3 or not all(math.isfinite(x) for x in com):
        raise ValueError(f'{where}: <inertial><origin xyz="..."/> must be three numbers, '
                         f'got {text!r}')
    return mass, np.array(com)


def _below(urdf, link: str, stop: Optional[str]) -> list:
    """Links of the subtree at ``link``, without the subtree at ``stop``."""
    children: Dict[str, list] = {}
    for joint in urdf.joints.values():
        children.setdefault(joint.parent, []).append(joint.child)
    out, waiting = [], [link]
    while waiting:
        current = waiting.pop()
        if current == stop or current in out:
            continue
        out.append(current)
        waiting.extend(children.get(current, ()))
    return out


def chain_inertials(urdf, base: str, movable, frames) -> list:
    """
    Return the Inertial of each movable joint (None where nothing has mass).

    ``movable``: the chain's movable URDF joints, base to tip; ``frames``: each one's
    DH frame at q = 0 in the base link (4x4).
    """
    out = []
    for k, joint in enumerate(movable):
        stop = movable[k + 1].child if k + 1 < len(movable) else None
        mass, moment = 0.0, np.zeros(3)
        for link in _below(urdf, joint.child, stop):
            body = urdf.inertials.get(link)
            if body is None or body[0] == 0:
                continue
            pose = urdf.rest_pose(base, link)
            mass += body[0]
            moment += body[0] * (pose[:3, :3] @ body[1] + pose[:3, 3])
        if mass == 0:
            out.append(None)
            continue
        F = frames[k]
        com = F[:3, :3].T @ (moment / mass - F[:3, 3])
        out.append(Inertial(mass, tuple(float(x) for x in com)))
    return out
