"""Training of the embedded perception model: data shards, the frozen-backbone feature cache,
the query sampler, losses and matching, the DDP loop, presence calibration, evaluation and the
``train`` / ``eval-perception`` commands. It may import everything in perception; nothing
outside it imports it (tests/architecture/test_layering.py), except sim/episodes/generate.py
for the query sampler, until episodes get a command generator of their own (issue 17).
"""
