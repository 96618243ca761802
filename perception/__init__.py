"""Perception: N views + one command -> per-view masks and a metric 3D target (the TrianguLang
paper). The bottom layer: it imports neither ``manipulation`` nor ``sim``, and nothing here but
``perception/training`` imports ``perception.training`` (tests/architecture/test_layering.py).

capture (the View / Capture type every camera delivers), localizer (the predictor), result,
decision, instances, proposals, consistency, centroid, presence (the calibrated presence rules),
nearest; language/ (the command grammar, WordNet, the object vocabulary), spatial/ (spatial
selection and the resolver of a parse), geometry/ (calibrated, pose-free, DA3), backbones/
(sim, SAM3, text), modeling/ (the GASA decoder and its pixel inputs), cameras/, training/
(data, losses, loops, evaluation: inference never imports it).
"""
