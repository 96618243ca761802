"""Command modules of the training code (train, eval-perception): each is `add_arguments(parser)`
and `run(args) -> int`, a thin front over perception.training."""
