"""The names of the perception modes and geometries an episode can run (no heavy imports: the
command line lists them in its help). The modes themselves: ``sim.episodes.perception_modes``."""

GEOMETRIES = ("calibrated", "posefree")
ABLATIONS = ("no_gasa", "no_pe", "neither", "rbf", "cross_view")
MODES = ("trianguLang", "oracle", "gt_masks", "gasa", *ABLATIONS, "backbone_alone")
