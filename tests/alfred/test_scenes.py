import numpy as np
import pytest

from escape_jax import categories as cat
from escape_jax.alfred import scenes, sizes
from escape_jax.alfred.data import load_layout
from escape_jax.config import SimConfig
from escape_jax.sim.state import cell_of


@pytest.mark.parametrize("which", ["kitchen", "bedroom"])
def test_reachable_cells_are_navigable_and_walls_are_not(which, request):
    trajs, scene, info, cfg = request.getfixturevalue(which)
    nav = np.asarray(scene.nav)
    for x, z in load_layout(info.name)["layout"]:
        ix, iz = np.asarray(cell_of(scene, np.array([x, z], np.float32)))
        assert nav[ix, iz], (x, z)
    plan = info.extra["plan"]
    assert plan.walls, "a room has walls"
    cells = np.array(sorted(plan.nav), np.float32) * scenes.CELL
    for lo, hi in plan.walls:      # no wall stands on a navigable cell
        inside = ((cells[:, 0] > lo[0]) & (cells[:, 0] < hi[0])
                  & (cells[:, 1] > lo[2]) & (cells[:, 1] < hi[2]))
        assert not inside.any()
    # outside the room's cells nothing is navigable
    assert nav.sum() == len(plan.nav)


def test_every_expert_pose_is_navigable(kitchen):
    trajs, scene, info, cfg = kitchen
    nav = np.asarray(scene.nav)
    for t in trajs:
        for x, z, _, _ in sizes.expert_poses(t):
            ix, iz = np.asarray(cell_of(scene, np.array([x, z], np.float32)))
            assert nav[ix, iz]


def test_fixtures_sit_at_their_objectid_positions(kitchen):
    trajs, scene, info, cfg = kitchen
    # every openable of the layout and every fixture the plans name is a scene object
    for oid in load_layout(info.name)["openable"]:
        assert any(scenes.same_place(oid, o) for o in info.object_ids if o.count("|") >= 3), oid
    plan = info.extra["plan"]
    for f in plan.fixtures:
        if f.source == "placed":
            continue
        i = info.index_of(f.object_id)
        lo = np.asarray(scene.obj_pos0[i]) - np.asarray(scene.obj_half[i]) * [1, 0, 1]
        hi = np.asarray(scene.obj_pos0[i]) + np.asarray(scene.obj_half[i]) * [1, 2, 1]
        p = sizes.id_pos(f.object_id)
        # the box is near its pivot (the pivot may sit on its rim or above it, as for a basin)
        gap = np.maximum(np.maximum(lo - p, p - hi), 0)
        assert np.linalg.norm(gap) < 0.6, (f.object_id, lo, hi)
        assert info.types[i] == f.type
        assert scene.obj_type[i] == cat.TYPE_ID[f.type]


def test_fixtures_keep_clear_of_navigable_cells(bedroom):
    trajs, scene, info, cfg = bedroom
    plan = info.extra["plan"]
    cells = np.array(sorted(plan.nav), np.float32) * scenes.CELL
    for f in plan.fixtures:
        if f.lo[1] > plan.floor_y + 1.7:
            continue
        inside = ((cells[:, 0] > f.lo[0] + 0.01) & (cells[:, 0] < f.hi[0] - 0.01)
                  & (cells[:, 1] > f.lo[2] + 0.01) & (cells[:, 1] < f.hi[2] - 0.01))
        assert not inside.any(), f.object_id


def test_every_object_type_of_the_floor_plan_is_present(kitchen, valid_seen):
    trajs, scene, info, cfg = kitchen
    present = {t for t in info.types if t}
    moved = {p["objectName"].rsplit("_", 1)[0] for t in trajs for p in t["scene"]["object_poses"]}
    for typ in load_layout(info.name)["objects"]:
        assert typ in present or typ in moved, typ


def test_plan_round_trips_through_json(bedroom):
    trajs, scene, info, cfg = bedroom
    plan = info.extra["plan"]
    again = scenes.PlanModel.from_json(plan.to_json())
    s2, _ = scenes.build_plan_scene(again, cfg)
    np.testing.assert_allclose(np.asarray(s2.box_lo), np.asarray(scene.box_lo), atol=1e-3)
    assert again.nav == plan.nav


def test_build_is_deterministic(bedroom):
    trajs, scene, info, cfg = bedroom
    s2, i2 = scenes.build_scene(info.name, trajs, cfg=cfg)
    assert i2.object_ids == info.object_ids
    for a, b in zip(np.asarray(s2.box_lo), np.asarray(scene.box_lo)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(np.asarray(s2.box_color), np.asarray(scene.box_color))


def test_capacity_and_missing_layout_errors(bedroom):
    trajs, scene, info, cfg = bedroom
    plan = info.extra["plan"]
    with pytest.raises(ValueError, match="alfred_config"):
        scenes.build_plan_scene(plan, SimConfig.tiny(max_objects=8))
    fake = [dict(trajs[0], scene=dict(trajs[0]["scene"], floor_plan="FloorPlan10"))]
    with pytest.raises(FileNotFoundError, match="FloorPlan10"):
        scenes.build_scene("FloorPlan10", fake, cfg=cfg)
    with pytest.raises(ValueError, match="no trajectory"):
        scenes.build_scene("FloorPlan24", trajs, cfg=cfg)


def test_coordinate_ids_decode():
    assert scenes._coord_id(["DeskLamp", [11.04, 11.04, -13.28, -13.28, 3.56, 3.56]]) == \
        "DeskLamp|+02.76|+00.89|-03.32"
    assert scenes._coord_id(["SinkBasin", [-4, -4, 8, 8, 3.6, 3.6]]) == "Sink|-01.00|+00.90|+02.00|SinkBasin"



def test_a_basin_the_plan_names_by_its_coordinates_is_the_named_basin_beside_it():
    """The planner's coordinates are the basin's own position, its objectId the sink's: one
    basin (the nearest named one within 0.5 m), never a second fixture."""
    coord = lambda x, z: ["SinkBasin", [4 * x, 4 * x, 4 * z, 4 * z, 3.6, 3.6]]  # noqa: E731
    act = lambda oid: {"api_action": {"action": "PutObject", "receptacleObjectId": oid}}  # noqa: E731
    plan = {"high_pddl": [{"planner_action": {"coordinateReceptacleObjectId": c}}
                          for c in (coord(-0.84, 3.09), coord(-0.84, 3.10), coord(3.0, 3.0))],
            "low_actions": [act("Sink|-00.85|+00.95|+03.14|SinkBasin"),
                            act("Sink|-01.94|+00.95|+03.14|SinkBasin")]}
    trajs = [{"plan": plan}]
    ids = scenes.fixed_object_ids(trajs, {})
    assert sorted(ids) == ["Sink|+03.00|+00.90|+03.00|SinkBasin", "Sink|-00.85|+00.95|+03.14|SinkBasin",
                           "Sink|-01.94|+00.95|+03.14|SinkBasin"]
    assert scenes.basin_twins(trajs, ids) == {
        "Sink|-00.84|+00.90|+03.09|SinkBasin": "Sink|-00.85|+00.95|+03.14|SinkBasin"}

def test_saved_plans_are_read_by_replay(tmp_path, bedroom):
    from escape_jax.alfred import replay
    trajs, scene, info, cfg = bedroom
    (tmp_path / "FloorPlan302.json").write_text(__import__("json").dumps(info.extra["plan"].to_json()))
    plan = scenes.load_plan(tmp_path / "FloorPlan302.json")
    assert plan.name == "FloorPlan302" and len(plan.fixtures) == len(info.extra["plan"].fixtures)
    rep = replay.replay(trajs[:1], cfg=cfg, plans=tmp_path)
    assert rep["metrics"][0]["n"] == 1


def test_sight_into_an_open_cabinet_enters_through_its_front():
    """A steep view of a vanity's contents crosses the front plane above the cabinet's top;
    the front moves back until the line enters through it, and no further."""
    f = scenes.Fixture("Cabinet|-02.83|+00.31|-00.56", "Cabinet",
                       np.array([-2.96, 0.04, -0.80], np.float32),
                       np.array([-2.69, 0.59, -0.31], np.float32), front=1)
    eye = np.array([-2.5, 1.576, -0.5], np.float32)
    cloth = np.array([-2.93, 0.07, -0.60], np.float32)
    scenes._sight_through_front(f, eye, cloth)
    d = cloth - eye
    t = (f.hi[0] - eye[0]) / d[0]
    at_front = eye + t * d
    assert -2.80 < f.hi[0] < -2.75 and f.hi[0] > cloth[0] + 0.05
    assert f.lo[1] < at_front[1] < f.hi[1]
    before = f.hi.copy()
    scenes._sight_through_front(f, eye, cloth)          # already seen through the front
    np.testing.assert_array_equal(f.hi, before)
    back = np.array([-2.0, 1.576, -0.5], np.float32)     # a view from behind the front: no cut
    g = scenes.Fixture("Cabinet|x", "Cabinet", np.array([-2.96, 0.04, -0.80], np.float32),
                       np.array([-2.69, 0.59, -0.31], np.float32), front=0)
    lo, hi = g.lo.copy(), g.hi.copy()
    scenes._sight_through_front(g, back, cloth)
    np.testing.assert_array_equal(g.lo, lo)
    np.testing.assert_array_equal(g.hi, hi)


def test_a_line_of_sight_to_a_thing_at_a_cabinets_back_enters_through_its_front():
    """FloorPlan7: a mug stands 2 cm behind the fitted back of a low cabinet (its fit is
    shallower than the asset); the expert's line of sight from above still enters the front."""
    f = scenes.Fixture("Cabinet|+00.38|+00.37|-01.24", "Cabinet", np.array([-0.077, 0.108, -1.396], np.float32),
                       np.array([0.443, 0.418, -1.218], np.float32), front=5)
    eye = np.array([0.25, 1.576, -0.55], np.float32)     # the top face is nearer: cut
    mug = np.array([0.09, 0.11, -1.413], np.float32)
    top = eye + (f.hi[1] - eye[1]) / (mug - eye)[1] * (mug - eye)
    assert top[2] < f.hi[2]                              # it crossed the top face
    scenes._sight_through_front(f, eye, mug)
    d = mug - eye
    at_front = eye + (f.hi[2] - eye[2]) / d[2] * d
    assert f.hi[2] < -1.218 and f.lo[1] < at_front[1] < f.hi[1]
    far = np.array([0.09, 0.11, -1.50], np.float32)     # well behind it: not this cabinet's
    g = scenes.Fixture("Cabinet|x", "Cabinet", np.array([-0.077, 0.108, -1.396], np.float32),
                       np.array([0.443, 0.418, -1.218], np.float32), front=5)
    scenes._sight_through_front(g, eye, far)
    assert g.hi[2] == pytest.approx(-1.218)


def test_a_basin_holds_what_lies_in_it_at_its_bottom():
    """A soap bar low in a bathtub basin lowers the basin's top to the bar (a counter would
    lift its bottom over it instead, and hide it)."""
    box = lambda: (np.array([-4.6, 0.16, 2.35], np.float32), np.array([-3.65, 0.57, 2.6], np.float32))
    soap = (np.array([-4.25, 0.20, 2.45], np.float32), np.array([-4.16, 0.22, 2.50], np.float32))
    basin = scenes.Fixture("Bathtub|-04.0|+00.3|+02.5|BathtubBasin", "BathtubBasin", *box(), front=1)
    scenes._carve(basin, *soap)
    assert basin.hi[1] == pytest.approx(0.20) and basin.lo[1] <= 0.18
    counter = scenes.Fixture("CounterTop|x", "CounterTop", *box(), front=1)
    scenes._carve(counter, *soap)
    assert counter.lo[1] > 0.22 and counter.hi[1] == pytest.approx(0.57)


def test_twin_basins_leave_no_sliver_of_counter_between_them():
    counter = scenes.Fixture("CounterTop|x", "CounterTop", np.array([-2.4, 0.78, 3.03], np.float32),
                             np.array([-0.3, 1.1, 3.39], np.float32), front=4)
    basin = lambda z0, z1: scenes.Fixture("Sink|x|SinkBasin", "SinkBasin",  # noqa: E731
                                          np.array([-1.1, 0.5, z0], np.float32),
                                          np.array([-0.5, 0.8, z1], np.float32), front=4)
    holes = [scenes._hole(counter, b.lo, b.hi) for b in (basin(3.10, 3.21), basin(3.24, 3.36))]
    assert holes[0][0][2] == pytest.approx(3.10) and holes[1][1][2] > 3.39   # 3 cm to the edge: cut
    gaps = scenes._gaps(holes)
    assert len(gaps) == 1
    (lo, hi), = gaps
    assert lo[2] < 3.21 and hi[2] > 3.24 and lo[0] == pytest.approx(-1.1) and hi[0] == pytest.approx(-0.5)
    assert scenes._gaps([holes[0], (np.array([-1.1, 0.5, 3.4]), np.array([-0.5, 0.8, 3.5]))]) == []


def test_a_basin_cuts_a_hole_in_its_counter_but_not_in_the_faucet_over_it():
    """FloorPlan4: the faucet's fitted box reaches over the basin; cut, it was hidden."""
    box = lambda typ, lo, hi: scenes.Fixture(typ + "|x", typ, np.array(lo, np.float32),  # noqa: E731
                                             np.array(hi, np.float32), front=4)
    counter = box("CounterTop", [-3.0, 0.79, 0.07], [-0.9, 0.9, 0.69])
    basin = box("SinkBasin", [-1.74, 0.47, 0.19], [-1.04, 0.91, 0.55])
    faucet = box("Faucet", [-1.66, 1.30, -0.01], [-1.26, 1.58, 0.33])
    scenes._cut_basin_holes([counter, basin, faucet])
    assert len(counter.holes) == 1 and faucet.holes == [] and basin.holes == []
    (lo, hi), = counter.holes
    assert lo[0] == pytest.approx(-1.74) and hi[0] == pytest.approx(-1.04)


def test_a_fixture_standing_on_another_lowers_its_top_and_one_under_it_lifts_its_bottom():
    table = lambda: scenes.Fixture("SideTable|x", "SideTable", np.array([0.76, 1.12, 0.55], np.float32),  # noqa: E731
                                   np.array([1.22, 1.81, 1.15], np.float32), front=0)
    oven = scenes.Fixture("Microwave|x", "Microwave", np.array([1.04, 1.21, 0.54], np.float32),
                          np.array([1.41, 1.53, 1.18], np.float32), front=0)
    f = table()
    scenes._carve_fixture(f, oven, floor_y=0.0)       # its centre is just outside: a share test
    assert f.hi[1] == pytest.approx(1.21)
    counter = scenes.Fixture("CounterTop|x", "CounterTop", np.array([0.7, 0.0, 0.5], np.float32),
                             np.array([1.3, 0.95, 1.2], np.float32), front=0)
    cabinet = scenes.Fixture("Cabinet|x", "Cabinet", np.array([0.8, 0.05, 0.6], np.float32),
                             np.array([1.2, 0.7, 1.1], np.float32), front=0)
    scenes._carve_fixture(counter, cabinet, floor_y=0.0)   # standing on the floor under it
    assert counter.lo[1] == pytest.approx(0.71) and counter.hi[1] == pytest.approx(0.95)


def test_a_basin_slides_along_the_line_of_sight_onto_its_pivot():
    pivot = np.array([-0.26, 0.66, 1.92], np.float32)
    half = np.array([0.095, 0.1, 0.2], np.float32)
    eye_floor = np.array([-1.0, 0.0, 2.0], np.float32)
    centre = np.array([-0.054, 0.423, 1.917], np.float32)    # fitted too far and too low
    off = scenes._onto_pivot(pivot, centre - pivot, half, [eye_floor])
    new = pivot + off
    assert abs(new[0] - pivot[0]) <= half[0] + 1e-3 and new[1] > centre[1] + 0.1
    eye = eye_floor + [0, scenes.CAMERA_HEIGHT, 0]
    cross = np.cross(new - eye, centre - eye)            # still on the same line of sight
    assert np.linalg.norm(cross) < 1e-3 * np.linalg.norm(new - eye) * np.linalg.norm(centre - eye) + 1e-4
    np.testing.assert_array_equal(scenes._onto_pivot(pivot, np.zeros(3, np.float32), half, [eye_floor]), 0)


def test_a_faucet_washes_the_basin_whose_edge_it_stands_at():
    far_centre = scenes.Fixture("a", "SinkBasin", np.array([-0.6, 0.44, 2.85], np.float32),
                                np.array([-0.1, 0.68, 3.09], np.float32), front=4)
    near_edge = scenes.Fixture("b", "SinkBasin", np.array([-0.46, 0.0, 2.69], np.float32),
                               np.array([-0.19, 0.89, 3.23], np.float32), front=0)
    faucet = np.array([-0.32, 3.32], np.float32)
    assert min((far_centre, near_edge), key=lambda b: scenes._footprint_distance(faucet, b)) is near_edge


def test_a_fridges_shelves_are_where_its_things_stand():
    fridge = scenes.Fixture("Fridge|x", "Fridge", np.array([0.0, 0.0, 0.0], np.float32),
                            np.array([0.7, 1.8, 0.8], np.float32), front=1)    # opens to +x
    scenes._set_surface(fridge)
    thing = lambda x, y: (np.array([x - 0.04, y, 0.36], np.float32),  # noqa: E731
                          np.array([x + 0.04, y + 0.1, 0.44], np.float32))
    boxes = [thing(0.3, 0.80), thing(0.35, 0.82), thing(0.4, 0.79), thing(0.25, 1.50),
             thing(0.3, 0.05), thing(2.0, 1.0)]                 # one on its floor, one outside
    scenes._fit_shelves(fridge, boxes)
    assert fridge.shelves == pytest.approx([0.80, 1.50])
    assert fridge.surf_lo[0] == pytest.approx(0.23) and fridge.surf_hi[0] == pytest.approx(0.42)
    assert fridge.surf_lo[2] == pytest.approx(0.38) and fridge.surf_hi[2] == pytest.approx(0.42)
    back = scenes.Fixture.from_json(fridge.to_json())
    assert back.shelves == pytest.approx(fridge.shelves)


def test_a_fixture_overlapping_an_openables_corner_moves_off_it():
    """FloorPlan3: a wall shelf's bottom reaches 6 cm into the microwave under it."""
    shelf = scenes.Fixture("SideTable|x", "SideTable", np.array([0.756, 1.465, 0.551], np.float32),
                           np.array([1.219, 1.812, 1.148], np.float32), front=0)
    mw = scenes.Fixture("Microwave|x", "Microwave", np.array([1.037, 1.207, 0.542], np.float32),
                        np.array([1.406, 1.527, 1.176], np.float32), front=0)
    scenes._carve_fixture(shelf, mw, floor_y=0.223)
    assert shelf.lo[1] == pytest.approx(1.527) and shelf.hi[1] == pytest.approx(1.812)
    deep = scenes.Fixture("SideTable|y", "SideTable", np.array([0.756, 1.3, 0.551], np.float32),
                          np.array([1.219, 1.812, 1.148], np.float32), front=0)
    scenes._push_off(deep, mw)                                   # 0.18 m in: left alone
    assert deep.lo[1] == pytest.approx(1.3)
