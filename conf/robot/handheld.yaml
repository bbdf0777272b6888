# The demonstrator: a person walking with a hand-held ZED Mini 0.3-0.5 m above the floor (paper IV-A).
# Walking speed up to 1.4 m/s; radius is the person's body footprint.
_target_: viden.sim.robots.RobotSpec
name: handheld
radius: 0.25
max_lin: 1.4
max_ang: 2.0
holonomic: true
camera_height: 0.4
camera_pitch: 0.0
max_lin_acc: 1.0
max_ang_acc: 4.0
