"""The command-line interface: a thin shim over the Python API.

Each subcommand is one module here with ``add_arguments(parser)`` and ``run(args) -> int``;
:func:`vegasim.cli.main.main` wires them up. Heavy imports (torch, numba, pyvista) happen
inside ``run`` so that ``vegasim --help`` stays fast.
"""
