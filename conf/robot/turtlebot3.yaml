# TurtleBot 3 Burger: differential drive (unicycle), 0.22 m/s, 2.84 rad/s, footprint radius 0.105 m.
_target_: viden.sim.robots.RobotSpec
name: turtlebot3
radius: 0.105
max_lin: 0.22
max_ang: 2.84
holonomic: false
camera_height: 0.2
camera_pitch: 0.0
max_lin_acc: 1.0
max_ang_acc: 4.0
