"""Temporal stability (issue 29 item 3): the frame-to-frame change of the voxels that nothing moving
reaches, for the baker and for the photon baseline at equal error (tools/bench --size temporal).

The scene (`frame_scene`): a 4 m floor parted by a diffuse wall (the plane x = 0, 2 m high), a
static glass sphere (radius 0.5) on the left and a small glass bead (radius 0.12) gliding 5 cm per
frame along y on the right, 0.3 m above the floor, each under a point light of its own above it. A
user animating the bead wants the sphere's caustic to stay still.

Which voxels nothing moving reaches: those left of the wall (x < -4 voxels; `static_mask`:
the bead's light ends on the wall's right face, and its terminal sections reach 2.5 voxels behind
it) and not below the floor (the terminal sections of grazing beams on the floor right of the wall
run on beneath it, under the wall: paper Fig. 8's extension, 2.5 voxels deep along the floor's
normal), lit in both frames of the finer bake below. No light path meets the bead and then the left floor: the wall hides the sphere and the
left floor from the bead (every line from the bead to them crosses x = 0 below the wall's top), and
light leaving the bead over the wall climbs and escapes. (A glass bead with nothing in its way
would reach the whole floor, faintly, by Fresnel reflection: nothing would be static.) As a check
of that claim the same change is reported for a finer bake of every frame (`REFERENCE`: 4 times the
light-image cells per face edge): it must be zero too.

On those voxels, per transition k -> k + 1 and estimator: the relative L1 change
sum |X_k+1 - X_k| / sum X_k and the number of voxels that changed at all (`frame_change`).
  * the baker at the bench's setting (`BAKE`): its goal is exactly zero (the exit status fails the
    run otherwise: a bake that depends on something that did not change is a bug);
  * photons at equal error (the smallest count of `PHOTONS` whose rel. L1 at frame 1 against the
    reference is at most the baker's), with the same seed every frame (a deterministic photon
    renderer's best case) and with the frame number as seed (animated noise, the common default).
    Reported, not judged: that is the flicker a user sees.

Incremental re-bake (issue 29 item 2, `incremental`): data/scenes/glass_bead_moving.gltf (a glass
bead rolling beside a still glass sphere; the bead carries a few per cent of the caustic power) at
fixed bounds (INCREMENTAL_SETTINGS: automatic bounds follow the light and would change the grid
every frame), frames INCREMENTAL_FRAMES baked twice: with --no-incremental and incrementally.
Per frame after the first: the bake's `seconds` (its --stats; process start and file output
excluded) of each, their ratio (the goal: at most INCREMENTAL_GOAL), the tiles traced, and whether
the two files are the same bytes (they must be).
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Sequence, Tuple

FRAMES = [1, 2, 3, 4]
WALL_HEIGHT = 2.0
# Light the bead sends onto the wall's right face ends there, but its terminal sections reach 2.5
# voxels behind the face (bake.receiver_extension_voxels, paper Fig. 8) and deposit one voxel wider
# (the box filter): the mask starts 4 voxels left of the wall.
WALL_CLEARANCE_VOXELS = 4.0
BEAD_STEP = 0.05   # metres per frame, along +y
VOXEL_SIZE = 0.025
BAKE = {"light_image_resolution": 32, "light_image_max_level": 3}
REFERENCE = {"light_image_resolution": 128, "light_image_max_level": 3}
PHOTONS = [10**5, 3 * 10**5, 10**6, 3 * 10**6, 10**7]
INCREMENTAL_SCENE = "glass_bead_moving.gltf"
INCREMENTAL_FRAMES = (1, 9)
INCREMENTAL_SETTINGS = {"bounds": {"min": [-2.0, -2.0, -0.05], "max": [2.0, 2.0, 1.25]}}
INCREMENTAL_GOAL = 0.25  # an incremental frame's cost over the full bake's (issue 29's target)


def frame_scene(frame: int, bake: Dict[str, Any]) -> Dict[str, Any]:
    """The native scene of one frame (docs/scene-format.md), with the given bake settings."""
    bead_y = -0.1 + BEAD_STEP * (frame - FRAMES[0])
    settings = {"bounds": {"min": [-1.6, -1.0, -0.05], "max": [1.4, 1.0, 1.5]}, "voxel_size": VOXEL_SIZE,
                "max_specular_events": 8, "receiver_extension_voxels": 2.5}
    settings.update(bake)
    return {
        "version": 1,
        "lights": [{"name": "left", "position": [-0.7, 0.0, 3.0], "intensity": 10.0, "colour": [1.0, 1.0, 1.0]},
                   {"name": "right", "position": [0.75, 0.0, 3.0], "intensity": 10.0, "colour": [1.0, 1.0, 1.0]}],
        "materials": [{"name": "floor", "type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
                      {"name": "glass", "type": "dielectric", "ior": 1.5}],
        "shapes": [
            {"name": "floor", "type": "quad", "corner": [-2.0, -2.0, 0.0], "edge1": [4.0, 0.0, 0.0],
             "edge2": [0.0, 4.0, 0.0], "material": "floor"},
            {"name": "wall", "type": "quad", "corner": [0.0, -2.0, 0.0], "edge1": [0.0, 4.0, 0.0],
             "edge2": [0.0, 0.0, WALL_HEIGHT], "material": "floor"},
            {"name": "sphere", "type": "sphere", "center": [-0.7, 0.0, 0.9], "radius": 0.5, "material": "glass"},
            {"name": "bead", "type": "sphere", "center": [0.75, bead_y, 0.42], "radius": 0.12, "material": "glass"},
        ],
        "camera": {"eye": [0.0, -3.2, 2.4], "look_at": [0.0, 0.0, 0.45], "up": [0.0, 0.0, 1.0],
                   "fov_y_degrees": 40.0, "width": 640, "height": 480},
        "bake": settings,
    }


def write_frames(folder: str, stem: str, bake: Dict[str, Any]) -> str:
    """Writes FOLDER/STEM.0001.json ... (caustic-bake's numbered native sequence); returns the
    pattern FOLDER/STEM.####.json."""
    for f in FRAMES:
        with open(os.path.join(folder, "%s.%04d.json" % (stem, f)), "w") as out:
            json.dump(frame_scene(f, bake), out, indent=1)
    return os.path.join(folder, stem + ".####.json")


def frame_path(pattern: str, frame: int) -> str:
    return pattern.replace("####", "%04d" % frame)


def read_fluence(paths: Sequence[str]):
    """The fluence grids of the files as dense float64 arrays over the union of their active
    bounding boxes (pyopenvdb, numpy), and the index of the arrays' first voxel."""
    import numpy as np
    import pyopenvdb as vdb
    grids = [vdb.read(p, "fluence") for p in paths]
    lo, hi = None, None
    for g in grids:
        if g.activeVoxelCount() == 0:
            continue
        a, b = g.evalActiveVoxelBoundingBox()
        lo = a if lo is None else tuple(min(x, y) for x, y in zip(lo, a))
        hi = b if hi is None else tuple(max(x, y) for x, y in zip(hi, b))
    if lo is None:
        return [np.zeros((1, 1, 1)) for _ in grids], (0, 0, 0)
    shape = tuple(h - l + 1 for l, h in zip(lo, hi))
    out = []
    for g in grids:
        a = np.zeros(shape, dtype=np.float32)
        g.copyToArray(a, ijk=lo)
        out.append(a.astype(np.float64))
    return out, lo


def static_mask(x_k, x_next, first_index, voxel_size=VOXEL_SIZE, x_max=-WALL_CLEARANCE_VOXELS * VOXEL_SIZE):
    """The voxels left of the wall (centre x below x_max; voxel (i, j, k) is centred at
    (i, j, k) * voxel_size) and not below the floor (centre z >= 0), lit in both frames of x (dense
    arrays whose first voxel has index first_index)."""
    import numpy as np
    i = np.arange(x_k.shape[0]) + first_index[0]
    k = np.arange(x_k.shape[2]) + first_index[2]
    left = (i * voxel_size < x_max)[:, None, None]
    above = (k >= 0)[None, None, :]
    return left & above & (x_k > 0) & (x_next > 0)


def frame_change(x_k, x_next, mask) -> Dict[str, Any]:
    """Relative L1 change over the mask and the number of mask voxels that changed at all."""
    import numpy as np
    base = float(np.sum(np.abs(x_k[mask])))
    diff = np.abs(x_next[mask] - x_k[mask])
    return {"rel_l1_change": float(np.sum(diff)) / base if base > 0 else float("nan"),
            "changed_voxels": int(np.count_nonzero(diff)), "mask_voxels": int(np.count_nonzero(mask))}


def run_temporal(progs, work: str, log) -> Dict[str, Any]:
    """Runs the study (Programs from running.py) in WORK; returns its results (see markdown)."""
    folder = os.path.join(work, "temporal")
    os.makedirs(folder, exist_ok=True)
    ref_scenes = write_frames(folder, "reference", REFERENCE)
    bake_scenes = write_frames(folder, "bake", BAKE)
    frames = "%d-%d" % (FRAMES[0], FRAMES[-1])

    def bake_sequence(pattern, out_pattern, what):
        log("temporal: %s, frames %s" % (what, frames))
        stats = out_pattern.replace(".vdb", ".stats.json")
        progs.run([progs.bake, pattern, "--frames", frames, "-o", out_pattern, "--stats", stats, "--quiet",
                   "--threads", str(progs.threads)], "caustic-bake --frames")
        seconds = [json.load(open(frame_path(stats, f)))["seconds"] for f in FRAMES]
        return [frame_path(out_pattern, f) for f in FRAMES], seconds

    ref_vdbs, ref_seconds = bake_sequence(ref_scenes, os.path.join(folder, "reference.####.vdb"),
                                          "reference bakes (%s)" % json.dumps(REFERENCE))
    bake_vdbs, bake_seconds = bake_sequence(bake_scenes, os.path.join(folder, "bake.####.vdb"),
                                            "baker (%s)" % json.dumps(BAKE))
    first_scene = frame_path(bake_scenes, FRAMES[0])
    baker_error = progs.compare_grids(bake_vdbs[0], ref_vdbs[0], first_scene)["rel_l1"]

    # Photons at equal error, chosen at the first frame.
    ladder: List[Tuple[int, float, float]] = []
    chosen = None
    for n in PHOTONS:
        vdb = os.path.join(folder, "photons_ladder_%d.vdb" % n)
        run = progs.run_photons(first_scene, vdb, vdb + ".json", n, seed=1)
        err = progs.compare_grids(vdb, ref_vdbs[0], first_scene)["rel_l1"]
        ladder.append((n, err, run["time_s"]))
        log("temporal: photons %d: rel L1 %.4f (baker %.4f)" % (n, err, baker_error))
        if err <= baker_error:
            chosen = n
            break
    if chosen is None:
        chosen = PHOTONS[-1]
    photon_runs: Dict[str, List[str]] = {"photons, same seed": [], "photons, seed = frame": []}
    photon_seconds: Dict[str, List[float]] = {k: [] for k in photon_runs}
    for f in FRAMES:
        scene = frame_path(bake_scenes, f)
        for label, seed in (("photons, same seed", 1), ("photons, seed = frame", f)):
            vdb = os.path.join(folder, "photons_%s_%04d.vdb" % ("same" if label == "photons, same seed" else "frame", f))
            run = progs.run_photons(scene, vdb, vdb + ".json", chosen, seed=seed)
            photon_runs[label].append(vdb)
            photon_seconds[label].append(run["time_s"])

    log("temporal: reading %d grids" % (len(FRAMES) * 4))
    estimators = {"baker": bake_vdbs}
    estimators.update(photon_runs)
    reference, first_index = read_fluence(ref_vdbs + [p for k in estimators for p in estimators[k]])
    dense = {}
    n = len(FRAMES)
    dense["reference"] = reference[:n]
    offset = n
    for k in estimators:
        dense[k] = reference[offset:offset + n]
        offset += n
    transitions = []
    estimators = {"reference": ref_vdbs, **estimators}
    for i in range(n - 1):
        mask = static_mask(dense["reference"][i], dense["reference"][i + 1], first_index)
        lit = int(((dense["reference"][i] > 0) | (dense["reference"][i + 1] > 0)).sum())
        row = {"from": FRAMES[i], "to": FRAMES[i + 1], "lit_voxels": lit}
        for k in estimators:
            row[k] = frame_change(dense[k][i], dense[k][i + 1], mask)
        transitions.append(row)
        log("temporal: %d -> %d: mask %d of %d lit voxels; %s" % (
            FRAMES[i], FRAMES[i + 1], row["baker"]["mask_voxels"], lit,
            "; ".join("%s %.3g (%d changed)" % (k, row[k]["rel_l1_change"], row[k]["changed_voxels"]) for k in estimators)))
    return {"frames": FRAMES, "bake": BAKE, "reference": REFERENCE, "baker_rel_l1": baker_error,
            "bake_seconds": bake_seconds, "reference_seconds": ref_seconds, "photon_ladder": ladder,
            "photons": chosen, "photon_seconds": photon_seconds, "transitions": transitions,
            "estimators": list(estimators)}


def run_incremental(progs, work: str, scenes_dir: str, log) -> Dict[str, Any]:
    """The incremental re-bake study (module docstring); returns its results."""
    folder = os.path.join(work, "incremental")
    os.makedirs(folder, exist_ok=True)
    settings = os.path.join(folder, "settings.json")
    with open(settings, "w") as f:
        json.dump(INCREMENTAL_SETTINGS, f)
    scene = os.path.join(scenes_dir, INCREMENTAL_SCENE)
    frames = "%d-%d" % INCREMENTAL_FRAMES
    numbers = list(range(INCREMENTAL_FRAMES[0], INCREMENTAL_FRAMES[1] + 1))
    runs = {}
    for mode, extra in (("full", ["--no-incremental"]), ("incremental", [])):
        log("temporal: %s, frames %s, %s" % (INCREMENTAL_SCENE, frames, mode))
        out = os.path.join(folder, mode + ".####.vdb")
        stats = os.path.join(folder, mode + ".####.stats.json")
        progs.run([progs.bake, scene, "--settings", settings, "--frames", frames, "-o", out, "--stats", stats,
                   "--quiet", "--threads", str(progs.threads)] + extra, "caustic-bake --frames (%s)" % mode)
        runs[mode] = [(frame_path(out, f), json.load(open(frame_path(stats, f)))) for f in numbers]
    rows = []
    for k, f in enumerate(numbers):
        (full_vdb, full), (inc_vdb, inc) = runs["full"][k], runs["incremental"][k]
        with open(full_vdb, "rb") as a, open(inc_vdb, "rb") as b:
            same = a.read() == b.read()
        reuse = inc.get("frame_reuse") or {}
        rows.append({"frame": f, "full_s": full["seconds"], "incremental_s": inc["seconds"],
                     "ratio": inc["seconds"] / full["seconds"] if full["seconds"] > 0 else float("nan"),
                     "tiles": reuse.get("tiles", 0), "traced_tiles": reuse.get("traced_tiles", 0),
                     "full_bake_reason": reuse.get("full_bake_reason"), "same_bytes": same,
                     "beam_power_w": full.get("beam_power_w")})
        log("temporal: frame %d: full %.2f s, incremental %.2f s (%s of %s tiles traced), same bytes: %s" % (
            f, full["seconds"], inc["seconds"], reuse.get("traced_tiles"), reuse.get("tiles"), same))
    later = sorted(r["ratio"] for r in rows[1:])
    return {"scene": INCREMENTAL_SCENE, "settings": INCREMENTAL_SETTINGS, "frames": numbers, "rows": rows,
            "median_ratio": later[len(later) // 2] if later else float("nan"), "goal": INCREMENTAL_GOAL}


def incremental_is_exact(incremental: Dict[str, Any]) -> bool:
    return all(r["same_bytes"] for r in incremental["rows"])


def incremental_is_fast(incremental: Dict[str, Any]) -> bool:
    return incremental["median_ratio"] <= incremental["goal"]


def baker_is_stable(result: Dict[str, Any]) -> bool:
    """The goal: no voxel of the mask changes in the baker's frames (nor in the finer bake's, the
    check of the mask), and the mask is not empty."""
    return all(t[k]["changed_voxels"] == 0 and t[k]["mask_voxels"] > 0 for t in result["transitions"]
               for k in ("baker", "reference"))


def markdown(result: Dict[str, Any], command: str, machine: Dict[str, Any], elapsed: float) -> str:
    lines = ["# Temporal stability: the voxels nothing moving reaches, frame to frame", "",
             "Written by `%s` (tools/caustic_bench/temporal.py; its docstring has the method) on %s, "
             "%.0f s in all." % (command, machine.get("cpu", "this machine"), elapsed), "",
             "A glass sphere (static) and, beyond a diffuse wall, a glass bead gliding %g m per frame, "
             "frames %d-%d. Mask: the voxels left of the wall lit in both frames of a finer bake (%s; "
             "its own change there is the check that nothing moving reaches them). Baker: %s, rel. L1 %.4f at frame %d against the finer bake "
             "(%.2f s per frame, median). Photons at equal error: %d (the smallest count of the ladder "
             "whose rel. L1 is at most the baker's; ladder: %s)."
             % (BEAD_STEP, FRAMES[0], FRAMES[-1], json.dumps(result["reference"]), json.dumps(result["bake"]),
                result["baker_rel_l1"], FRAMES[0], sorted(result["bake_seconds"])[len(FRAMES) // 2],
                result["photons"], ", ".join("%d: %.4f in %.2f s" % t for t in result["photon_ladder"])), "",
             "| frames | lit voxels | mask | " + " | ".join(
                 "%s: rel. L1 change (voxels changed)" % k for k in result["estimators"]) + " |",
             "|---|---|---|" + "---|" * len(result["estimators"])]
    for t in result["transitions"]:
        lines.append("| %d -> %d | %d | %d | %s |" % (
            t["from"], t["to"], t["lit_voxels"], t["baker"]["mask_voxels"],
            " | ".join("%.3g (%d)" % (t[k]["rel_l1_change"], t[k]["changed_voxels"]) for k in result["estimators"])))
    lines += ["", "Goal: the baker changes no voxel of the mask: **%s**." % (
        "met" if baker_is_stable(result) else "NOT met"), ""]
    inc = result.get("incremental")
    if inc:
        lines += ["## Incremental re-bake", "",
                  "`%s` at fixed bounds (`--settings` %s), frames %d-%d, baked with `--no-incremental` and "
                  "incrementally; the bake's `seconds` from `--stats` (load and file output excluded)."
                  % (inc["scene"], json.dumps(inc["settings"]), inc["frames"][0], inc["frames"][-1]), "",
                  "| frame | full (s) | incremental (s) | ratio | tiles traced | same bytes |", "|---|---|---|---|---|---|"]
        for r in inc["rows"]:
            traced = ("%d of %d" % (r["traced_tiles"], r["tiles"])) if not r["full_bake_reason"] else \
                "all (%s)" % r["full_bake_reason"]
            lines.append("| %d | %.2f | %.2f | %.2f | %s | %s |" % (r["frame"], r["full_s"], r["incremental_s"], r["ratio"],
                                                                   traced, "yes" if r["same_bytes"] else "**NO**"))
        lines += ["", "Median ratio over the frames after the first: %.2f; goal at most %.2f: **%s**. Every frame "
                  "the same bytes as its full bake: **%s**." % (
                      inc["median_ratio"], inc["goal"], "met" if incremental_is_fast(inc) else "NOT met",
                      "yes" if incremental_is_exact(inc) else "NO"), ""]
    return "\n".join(lines)
