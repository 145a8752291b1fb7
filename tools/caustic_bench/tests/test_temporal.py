"""tools/bench --size temporal (caustic_bench/temporal.py): the mask of what nothing moving
reaches, the frame-to-frame change over it, the verdicts, and the frame scenes."""

import math

import numpy as np
import pytest

from caustic_bench import goals, temporal


def test_static_mask_keeps_voxels_left_of_the_wall_lit_in_both_frames():
    assert temporal.WALL_CLEARANCE_VOXELS == 4.0
    a = np.zeros((6, 1, 1))
    b = np.zeros((6, 1, 1))
    a[:, 0, 0] = [1.0, 1.0, 0.0, 1.0, 1.0, 1.0]
    b[:, 0, 0] = [1.0, 2.0, 1.0, 1.0, 1.0, 1.0]
    # first voxel index -6: centres at x = -6h .. -1h; the mask is x < -4h: indices -6, -5 (the
    # third, -4h, is not); the change of values does not matter, being lit in both does.
    mask = temporal.static_mask(a, b, (-6, 0, 0))
    assert mask[:, 0, 0].tolist() == [True, True, False, False, False, False]
    assert not temporal.static_mask(a, b, (-6, 0, -1)).any(), "below the floor (z < 0): not in the mask"
    a[1, 0, 0] = 0.0
    assert temporal.static_mask(a, b, (-6, 0, 0))[:, 0, 0].tolist() == [True, False, False, False, False, False]


def test_frame_change_is_relative_l1_and_counts_every_changed_voxel():
    mask = np.array([True, True, True, False])
    x = np.array([1.0, 2.0, 3.0, 100.0])
    y = np.array([1.0, 2.5, 2.0, 0.0])  # voxel 3 is outside the mask: its change does not count
    c = temporal.frame_change(x, y, mask)
    assert c["mask_voxels"] == 3
    assert c["changed_voxels"] == 2
    assert c["rel_l1_change"] == pytest.approx((0.5 + 1.0) / 6.0)
    same = temporal.frame_change(x, x.copy(), mask)
    assert same["changed_voxels"] == 0 and same["rel_l1_change"] == 0.0
    assert math.isnan(temporal.frame_change(x, y, np.zeros(4, dtype=bool))["rel_l1_change"])


def transition(baker_changed, mask_voxels=10, reference_changed=0):
    return {"baker": {"changed_voxels": baker_changed, "mask_voxels": mask_voxels, "rel_l1_change": 0.0},
            "reference": {"changed_voxels": reference_changed, "mask_voxels": mask_voxels, "rel_l1_change": 0.0}}


def test_the_baker_is_stable_only_when_no_mask_voxel_changed_and_the_mask_is_not_empty():
    assert temporal.baker_is_stable({"transitions": [transition(0), transition(0)]})
    assert not temporal.baker_is_stable({"transitions": [transition(0), transition(1)]})
    assert not temporal.baker_is_stable({"transitions": [transition(0, mask_voxels=0)]}), \
        "an empty mask measures nothing: it cannot meet the goal"
    assert not temporal.baker_is_stable({"transitions": [transition(0, reference_changed=3)]}), \
        "the finer bake changing there means the mask is wrong"


def test_incremental_verdicts():
    rows = [{"same_bytes": True}, {"same_bytes": True}]
    assert temporal.incremental_is_exact({"rows": rows})
    assert not temporal.incremental_is_exact({"rows": rows + [{"same_bytes": False}]})
    assert temporal.incremental_is_fast({"median_ratio": 0.2, "goal": 0.25})
    assert not temporal.incremental_is_fast({"median_ratio": 0.9, "goal": 0.25})
    assert not temporal.incremental_is_fast({"median_ratio": float("nan"), "goal": 0.25})


def test_the_frame_scenes_move_only_the_bead():
    first, second = temporal.frame_scene(1, temporal.BAKE), temporal.frame_scene(2, temporal.BAKE)
    shapes = {s["name"]: s for s in first["shapes"]}
    moved = {s["name"]: s for s in second["shapes"]}
    assert shapes["floor"] == moved["floor"] and shapes["sphere"] == moved["sphere"] and shapes["wall"] == moved["wall"]
    # the wall hides the sphere from the bead: the line between their tops crosses x = 0 below it
    bead, sphere = moved["bead"]["center"], shapes["sphere"]["center"]
    top = sphere[2] + shapes["sphere"]["radius"]
    at_wall = bead[2] + (top - bead[2]) * bead[0] / (bead[0] - sphere[0])
    assert at_wall < temporal.WALL_HEIGHT
    dy = moved["bead"]["center"][1] - shapes["bead"]["center"][1]
    assert dy == pytest.approx(temporal.BEAD_STEP)
    assert first["bake"]["light_image_resolution"] == temporal.BAKE["light_image_resolution"]


def test_exit_status_of_the_temporal_size_is_documented():
    assert goals.EXIT_TEMPORAL_GOAL == 5
