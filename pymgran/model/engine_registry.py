"""The engines' names, without the engines: Scene validates its engine against them
below the engines' layer (model/ imports no engine; pymgran.engines re-exports REGISTRY
and imports a module only when it is used)."""

#: Scene.engine -> (module, class) of the engine: the one list of engines (Scene validation
#: and the CLI's --engine read its names; the module is imported on first use only). A
#: module with a leading dot is relative to pymgran.engines, any other is absolute.
REGISTRY = {
    "pymunk": (".chipmunk", "PymunkEngine"),
    "reference": (".reference", "ReferenceEngine"),
}
