"""Test scenes and test data, shipped so that the tests, the benchmarks and a third party's own
tests build the same inputs: :mod:`.scenes` (Gaussian scenes for the renderer:
:func:`~.scenes.surface_scene`, :func:`~.scenes.edge_case_scene`) and :mod:`.colour` (a
textured sphere for the colour codec: :func:`~.colour.textured_sphere`) and :mod:`.overrides`
(a codec small enough to encode a reduced scene in seconds). Nothing in the
simulator itself imports this package.
"""
