"""Robot backends: the RobotBackend ABC (base.py) and the real UR10e through ur_rtde (rtde.py,
which alone imports the SDK) with its Robotiq gripper client (robotiq.py). The MuJoCo backend
lives in sim/backend.py (sim sits above manipulation)."""
