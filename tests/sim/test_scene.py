"""Scene files: round trip, validation errors that name file, field and value."""

import pytest
import yaml

from viden.sim.playable import load_scene
from viden.sim.scene import Box, Cylinder, MovingObstacle, Push, Scene, SceneError, Target, Wall, save_scene


def _scene() -> Scene:
    return Scene(
        name="rt",
        level="hard",
        robot_start=(-5.0, 0.25, 0.1),
        target=Target((3.0, 1.0), path=((3.0, -1.0), (2.0, -2.0)), speed=0.8, start_time=5.0),
        obstacles=(Cylinder(0.1, 0.2, 0.3, 3.0), Box(1.0, 2.0, 1.5, 0.5, 0.3, 0.45), Wall((0, 3), (4, 3), 0.1, 2.0)),
        lighting="low",
        pushes=(Push(3.0, 0.3, -0.1),),
        moving_obstacles=(MovingObstacle(Box(0.0, 2.0, 0.6, 0.6, 0.0, 0.8), 4.0, (0.0, -0.5), 2.0),),
        time_limit=35.0,
    )


def test_round_trip(tmp_path):
    scene = _scene()
    assert load_scene(save_scene(scene, tmp_path / "rt.yaml")) == scene


def test_minimal_hand_written(tmp_path):
    p = tmp_path / "mini.yaml"
    p.write_text(
        "name: mini\nrobot_start: [0, 0, 0]\ntarget: {start: [4, 0]}\n"
        "obstacles:\n  - {type: cylinder, x: 2, y: 0, radius: 0.3}\n"
    )
    s = load_scene(p)
    assert s.obstacles == (Cylinder(2.0, 0.0, 0.3, 1.0),)
    assert s.goal_radius == 1.0 and s.target.path == ()


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda d: d["obstacles"][0].update(radius=-1), "scene bad.yaml: obstacles[0].radius must be > 0, got -1"),
        (lambda d: d["obstacles"][1].update(type="blob"), "obstacles[1].type must be one of"),
        (lambda d: d["obstacles"][1].update(widht=2), "obstacles[1].widht is not a known field"),
        (lambda d: d.update(lighting="dim"), "lighting must be one of ['normal', 'low'], got 'dim'"),
        (lambda d: d.update(robot_start=[0, 0]), "robot_start must be a list of 3 finite numbers, got [0, 0]"),
        (lambda d: d["target"].update(speed=0), "target.speed must be > 0, got 0"),
        (lambda d: d["disturbances"]["pushes"][0].update(t="soon"), "disturbances.pushes[0].t must be a finite"),
        (lambda d: d.pop("target"), "target is required"),
    ],
)
def test_bad_field_names_file_field_value(tmp_path, edit, needle):
    d = _scene().to_dict()
    edit(d)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(SceneError) as e:
        load_scene(p)
    assert needle in str(e.value)
    assert "bad.yaml" in str(e.value)


BOX_AROUND_THE_HUMAN = [
    {"type": "wall", "start": a, "end": b}
    for a, b in (([2, 0], [4, 0]), ([4, 0], [4, 2]), ([4, 2], [2, 2]), ([2, 2], [2, 0]))
]


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda d: d.update(robot_start=[0.1, 0.2, 0.0]),
         "robot_start [0.1, 0.2] puts a robot of radius 0.1 m inside obstacles[0], expected a start clear"),
        (lambda d: d["target"].update(start=[1.0, 2.0]),
         "target.start [1.0, 2.0] puts the human's centre inside obstacles[1]"),
        (lambda d: d.update(robot_start=[5.95, 0.0, 0.0]),
         "robot_start [5.95, 0.0] puts a robot of radius 0.1 m inside the fence"),
        (lambda d: d.update(robot_start=[7.0, 0.0, 0.0]),
         "robot_start [7.0, 0.0] is outside bounds [-6.0, -6.0, 6.0, 6.0], expected inside the arena"),
        (lambda d: d["target"].update(path=[[3.0, -1.0], [9.0, 9.0]]), "target.path[1] [9.0, 9.0] is outside bounds"),
        (lambda d: d["obstacles"].extend(BOX_AROUND_THE_HUMAN),
         "no path from robot_start [-5.0, 0.25] to the human at [3.0, 1.0] for a robot of radius 0.1 m"),
        (lambda d: d.update(time_limit=1e12),
         "time_limit must be at most 600 s (an episode must end), got 1000000000000.0"),
    ],
)  # fmt: skip
def test_a_scene_that_cannot_be_played_is_refused_at_load(tmp_path, edit, needle):
    d = _scene().to_dict()
    edit(d)
    p = tmp_path / "unplayable.yaml"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(SceneError) as e:
        load_scene(p)
    assert str(e.value).startswith("scene unplayable.yaml: ") and needle in str(e.value)


def test_a_yaml_syntax_error_names_the_file_and_line(tmp_path):
    p = tmp_path / "typo.yaml"
    p.write_text("name: typo\nrobot_start: [0, 0, 0\ntarget: {start: [4, 0]}\n")
    with pytest.raises(SceneError) as e:
        load_scene(p)
    assert str(e.value).startswith("scene typo.yaml: not valid YAML") and f'in "{p}", line 2' in str(e.value)


def test_an_arena_too_large_to_rasterise_or_too_many_obstacles_is_refused(tmp_path):
    from viden.sim.scene import SceneError, read_scene

    path = tmp_path / "huge.yaml"
    path.write_text(
        "name: huge\nbounds: [-1000000, -1000000, 1000000, 1000000]\nrobot_start: [0, 0, 0]\ntarget: {start: [3, 0]}\n"
    )
    with pytest.raises(SceneError) as e:
        read_scene(path)
    assert str(e.value) == (
        "scene huge.yaml: bounds must span at most 100 m a side (Table I's arenas: 12 m), "
        "got [-1000000.0, -1000000.0, 1000000.0, 1000000.0]"
    )
    box = "{type: box, x: 2, y: 2, length: 0.5, width: 0.5, height: 0.5}"
    path.write_text(
        "name: many\nrobot_start: [0, 0, 0]\ntarget: {start: [3, 0]}\nobstacles: [" + ", ".join([box] * 1001) + "]\n"
    )
    with pytest.raises(SceneError, match=r"obstacles must hold at most 1000 obstacles, got 1001$"):
        read_scene(path)
