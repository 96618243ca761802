"""Command modules of this layer: each is `add_arguments(parser)` and `run(args) -> int`, a
thin front over library code that sim.cli dispatches lazily."""
