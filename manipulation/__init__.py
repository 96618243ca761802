"""Manipulation: a target in the base frame -> UR10e grasps, IK, safety-checked commands, a
backend (the RobotBackend ABC in backends/base.py; ur_rtde inside backends/rtde.py only).
May import perception's types; never ``sim`` (tests/architecture/test_layering.py).

kinematics (DH model, the home pose), ik (closed form), diffik (mink), grasp / rim_grasp /
clearance, motion, safety, pick (the pick pipeline) and pick_config, calibration / hand_eye /
charuco, gripper, robot_io; robot_cli / calibrate_cli / bench are command modules.
"""
