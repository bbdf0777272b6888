"""Pictures: a PNG of a scene with a trajectory, and episode videos (GIF, MP4) with the known number of frames."""

import imageio.v2 as imageio
import numpy as np

from viden.camera import Intrinsics
from viden.sim.env import NavEnv
from viden.sim.render import episode_frame, save_scene_png, topdown_image
from viden.sim.robots import get_robot
from viden.sim.suites import make_suite
from viden.sim.world import World
from viden.video import count_frames, write_video


def test_scene_png(tmp_path):
    scene = make_suite("robustness", seed=0)[6]  # has a moving crate
    traj = np.array([scene.robot_start[:2], scene.target.start])
    path = save_scene_png(scene, tmp_path / "scene.png", [traj], labels=["straight"])
    img = imageio.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300


def test_topdown_marks_robot_human_and_obstacles():
    scene = make_suite("moderate", seed=0)[0]
    img = topdown_image(World(scene), robot_pose=np.array(scene.robot_start), size=120)
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    assert {(70, 70, 70), (220, 40, 40), (40, 90, 220)} <= colours


def test_topdown_draws_the_plan_in_magenta():
    scene = make_suite("easy", seed=0)[0]
    start = np.array(scene.robot_start)
    plan = start[None, :2] + np.outer(np.linspace(0.2, 2.0, 10), [np.cos(start[2]), np.sin(start[2])])
    img = topdown_image(World(scene), robot_pose=start, size=120, plan=plan)
    assert ((img == (220, 0, 220)).all(-1)).sum() >= 10
    assert not ((topdown_image(World(scene), robot_pose=start, size=120) == (220, 0, 220)).all(-1)).any()


def test_episode_videos(tmp_path):
    scene = make_suite("easy", seed=0)[0]
    env = NavEnv(scene, get_robot("go2"), intrinsics=Intrinsics.zed_mini(32, 32), render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    frames = []
    for _ in range(4):
        frames.append(episode_frame(obs["depth"], env.render()))
        obs, *_ = env.step(np.zeros((8, 2)))
    out = write_video(tmp_path / "ep.gif", frames, fps=10)
    back = imageio.mimread(out)
    assert len(back) == 4 and back[0].shape[:2] == frames[0].shape[:2] and count_frames(out) == 4
    mp4 = write_video(tmp_path / "ep.mp4", frames, fps=10)
    assert count_frames(mp4) == 4
    first = imageio.mimread(mp4)[0]  # padded with white to the 16-pixel macro blocks, never resampled
    assert first.shape[0] % 16 == 0 and first.shape[1] % 16 == 0 and first.shape[0] >= frames[0].shape[0]


def test_a_moving_obstacles_arrow_ends_where_the_world_moves_it_not_at_the_fence():
    import numpy as np

    from viden.sim.render import moving_ends
    from viden.sim.scene import Cylinder, MovingObstacle, Scene, Target
    from viden.sim.world import World

    walker = MovingObstacle(Cylinder(1.5, -1.3, 0.25, 1.7), t=1.0, velocity=(-0.6, 0.1), duration=5.0)
    scene = Scene("crossing", (0.0, -4.0, 1.57), Target((0.0, 2.0)), moving_obstacles=(walker,))
    assert scene.fence  # the fence's four boxes come first among the world's boxes
    start, end = moving_ends(walker)
    np.testing.assert_allclose(start, [1.5, -1.3])
    np.testing.assert_allclose(end, [1.5 - 3.0, -1.3 + 0.5])  # 5 s at (-0.6, 0.1) m/s
    world = World(scene)
    world.step(10.0)  # long after it stopped
    np.testing.assert_allclose(world.circles[0, :2], end, atol=1e-9)
