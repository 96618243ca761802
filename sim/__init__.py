"""The MuJoCo tabletop on top of both other layers: scenes (scene, scene_yaml loads them),
objects, arena, world, cameras, textures, backend (SimBackend), ground_truth, episodes/ (specs,
perception modes, the runner, the benchmark's summaries), emulator/ (a UR controller for the
real ur_rtde client), datagen, and the console entry point ``sim.cli`` that dispatches every
subcommand lazily. May import perception and manipulation.
"""
