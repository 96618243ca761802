"""Spatial language: the qualifier/relation vocabulary, the training queries' reader (parser),
object-aware selection, and the resolver of a command parse over 3D candidates (resolve)."""
