"""Scene files: round trip, validation errors that name file, field and value."""

import pytest
import yaml

from viden.sim.scene import Box, Cylinder, MovingObstacle, Push, Scene, SceneError, Target, Wall, load_scene, save_scene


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
