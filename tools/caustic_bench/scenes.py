"""Scene files and labels: where a scene named on the command line lives, a copy of it with bake
settings overridden, and the short labels of baker settings and photon counts."""

from __future__ import annotations

import json
import math
import os
from typing import Any, Dict

from .config import REPO


def scene_path(name: str) -> str:
    if os.path.sep in name or name.endswith(".json"):
        return os.path.abspath(name)
    return os.path.join(REPO, "data", "scenes", name + ".json")


def scene_name(name: str) -> str:
    return os.path.splitext(os.path.basename(name))[0]


def write_scene(src: str, bake_overrides: Dict[str, Any], dst: str) -> str:
    """Copies scene `src` to `dst` with bake settings overridden and mesh paths made absolute
    (they are relative to the scene's folder)."""
    with open(src) as f:
        scene = json.load(f)
    folder = os.path.dirname(os.path.abspath(src))
    for shape in scene.get("shapes", []):
        if isinstance(shape, dict) and isinstance(shape.get("file"), str) and not os.path.isabs(shape["file"]):
            shape["file"] = os.path.normpath(os.path.join(folder, shape["file"]))
    scene.setdefault("bake", {}).update(bake_overrides)
    with open(dst, "w") as f:
        json.dump(scene, f, indent=1)
    return dst


def setting_label(settings: Dict[str, Any]) -> str:
    short = {"light_image_resolution": "res", "light_image_max_level": "levels", "edge_refine_levels": "edge"}
    return " ".join("%s=%s" % (short.get(k, k), v) for k, v in settings.items()) or "scene default"


def photon_label(n: int) -> str:
    e = int(math.floor(math.log10(n)))
    m = n / 10**e
    return "N=%se%d" % (("%g" % m) if m != 1 else "1", e)
