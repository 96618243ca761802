"""Robot backends: the RobotBackend ABC (base.py) and the real UR10e through ur_rtde (rtde.py
and rtde_session.py, which alone import the SDK) with its Robotiq gripper client
(gripper_robotiq.py). The MuJoCo backend lives in sim/backend.py (sim sits above manipulation)."""
