"""The package is in layers, one folder each: every import between pymgran modules
(including those inside functions: tests/test_imports.py's graph) goes from a layer to
itself or to a lower one. The order is docs/layout.md's; a new folder is a new entry."""

from test_imports import import_graph, modules

#: lowest first. "pymgran" is the package root (__init__.py: __version__ and numba's cache
#: folder, no pymgran import); cli and api are the top, the only modules beside the folders.
LAYERS = ("pymgran", "model", "physics", "bed", "engines", "analysis", "run", "study", "render", "cli api")


def layer_of(module: str) -> int:
    """Index in LAYERS of a module (dotted, from pymgran): its folder's, or the top's."""
    parts = module.split(".")
    key = parts[1] if len(parts) > 1 else "pymgran"
    for i, names in enumerate(LAYERS):
        if key in names.split():
            return i
    raise AssertionError(f"{module} is in no layer of tests/test_layers.py's LAYERS {LAYERS}")


def upward(graph: dict) -> list[str]:
    """'importer (layer) -> imported (layer)' for every import to a higher layer."""
    return [
        f"{m} ({LAYERS[layer_of(m)]}) imports {d} ({LAYERS[layer_of(d)]})"
        for m in sorted(graph)
        for d in sorted(graph[m])
        if layer_of(d) > layer_of(m)
    ]


def test_every_module_is_in_a_layer():
    for m in modules():
        layer_of(m)


def test_imports_point_down_only():
    found = upward(import_graph(modules()))
    assert not found, "imports to a higher layer: " + "; ".join(found)


def test_an_upward_import_is_named():
    graph = {"pymgran.model.scene": {"pymgran.run.simulate"}, "pymgran.run.simulate": {"pymgran.model.scene"}}
    assert upward(graph) == ["pymgran.model.scene (model) imports pymgran.run.simulate (run)"]


def test_the_order_is_the_layout_docs():
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "layout.md").read_text()
    folders = [name + "/" for name in LAYERS[1:-1]]
    at = [text.index(f"\n  {f}") for f in folders]
    assert at == sorted(at), f"docs/layout.md lists the layers in another order than {folders}"
