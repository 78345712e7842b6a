"""rescam.scenes: the scene file format ``rescam-scenes/1``, its arrays, and simulators.

See docs/scene-format.md (format, units, angle convention) and docs/contracts.md (arrays).
"""

from .arrays import SceneArrays, from_arrays
from .errors import SceneFormatError
from .geometry import relative_location, relative_to_local, wrap_angle
from .io import load_scenes, loads_scenes, save_scenes, scene_set_from_arrays, scene_set_to_arrays
from .schema import FORMAT, Candidate, Geometry, Scene, SceneSet, Truth, Utterance
from .simulate import (EXPERIMENT1, EXPERIMENT2, SimulationSpec, ConceptSpec, simulate, simulate_experiment1,
                       simulate_experiment2, six_concepts_spec)

__all__ = [
    "SceneArrays", "from_arrays", "SceneFormatError", "relative_location", "relative_to_local", "wrap_angle",
    "load_scenes", "loads_scenes", "save_scenes", "scene_set_from_arrays", "scene_set_to_arrays",
    "FORMAT", "Candidate", "Geometry", "Scene", "SceneSet", "Truth", "Utterance",
    "EXPERIMENT1", "EXPERIMENT2", "SimulationSpec", "ConceptSpec", "simulate", "simulate_experiment1",
    "simulate_experiment2", "six_concepts_spec",
]
