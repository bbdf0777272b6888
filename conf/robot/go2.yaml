# Unitree Go2 quadruped with a ZED Mini on its head (paper section IV-B). Max speed is about 1.5 m/s;
# navigation uses 1.0 m/s. Moves sideways (holonomic).
_target_: viden.sim.robots.RobotSpec
name: go2
radius: 0.35
max_lin: 1.0
max_ang: 1.5
holonomic: true
camera_height: 0.28
camera_pitch: 0.0
max_lin_acc: 1.5
max_ang_acc: 4.0
