"""Load the one URDF into Drake's MultibodyPlant and into Pinocchio."""

from __future__ import annotations

import re

import pinocchio as pin
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from exotools import paths
from exotools.model.meshes import obj_copy

#: the package the robots' meshes come from, and the one of their OBJ copies for Meshcat
ROBOT_DATA_PACKAGE = "example-robot-data"
MESH_CACHE_PACKAGE = "exotools_mesh_cache"
_STL_URI = re.compile(rf'package://{ROBOT_DATA_PACKAGE}/([^"]+?\.stl)"', re.IGNORECASE)


def drake_urdf(urdf: str) -> str:
    """The URDF with its STL meshes pointed at OBJ copies, which Drake's Meshcat can show."""

    def swap(match: re.Match) -> str:
        obj = obj_copy(paths.example_robot_data_dir() / match.group(1))
        return f'package://{MESH_CACHE_PACKAGE}/{obj.name}"'

    return _STL_URI.sub(swap, urdf)


def add_to_plant(plant: MultibodyPlant, urdf: str):
    """Parse the model into `plant` (not finalized); returns its model instance.

    The URDF's transmissions become joint actuators with the joints' effort limits.
    """
    parser = Parser(plant)
    package_map = parser.package_map()
    package_map.Add(ROBOT_DATA_PACKAGE, str(paths.example_robot_data_dir()))
    cache = paths.cache_dir() / "meshes"
    cache.mkdir(parents=True, exist_ok=True)
    package_map.Add(MESH_CACHE_PACKAGE, str(cache))
    from exotools.errors import ExotoolsError

    try:
        (instance,) = parser.AddModelsFromString(drake_urdf(urdf), "urdf")
    except RuntimeError as e:
        lines = str(e).strip().splitlines()
        raise ExotoolsError(f"the model's URDF is not valid: {lines[0] if lines else e}") from None
    return instance


def make_plant(urdf: str, time_step: float = 0.0, configure=None) -> MultibodyPlant:
    """A finalized stand-alone plant of the model (no scene graph), for dynamics queries;
    `configure(plant)`, when given, runs before Finalize."""
    plant = MultibodyPlant(time_step)
    add_to_plant(plant, urdf)
    if configure is not None:
        configure(plant)
    plant.Finalize()
    return plant


def load_pinocchio(urdf: str) -> pin.Model:
    """The Pinocchio model with a free-flyer root joint (the pelvis); an invalid URDF is an
    ExotoolsError."""
    import xml.etree.ElementTree as ET

    from exotools.errors import ExotoolsError

    try:  # well-formed XML first: urdfdom prints its own parse errors to stderr
        root = ET.fromstring(urdf)
    except ET.ParseError as e:
        raise ExotoolsError(f"the model's URDF is not valid XML: {e}") from None
    if root.tag != "robot":
        raise ExotoolsError(
            f"the model's URDF is not valid: root element <{root.tag}>, not <robot>"
        )
    try:
        return pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
    except (ValueError, RuntimeError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ExotoolsError(f"the model's URDF is not valid: {first}") from None
