"""Check a scenario file, or show it fully resolved with every default filled in.

``vegasim scenario check FILE...`` validates each file as a run would before it starts, and
prints ``ok`` and what the run will cost: keys, types, finite numbers in representable
ranges, ``output.dir`` placeholders; the files it names (a device profile loaded and
validated, the bandwidth and viewpoint traces read, a PLY scene's frame 0, labels and
motions); whether the run fits this machine (memory, simulated time: refused in one line
when it cannot) and a rough size and time estimate. ``vegasim scenario show FILE`` prints
the resolved scenario as TOML; ``vegasim scenario keys`` prints every key with its default
and meaning.
"""

from __future__ import annotations

import argparse
import sys

HELP = "check or show scenario files"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=["check", "show", "keys"], help="what to do")
    p.add_argument("files", nargs="*", help="scenario files or shipped scenario names")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key (repeatable)",
    )


def run(args: argparse.Namespace) -> int:
    import tomli_w

    from ..errors import UserError
    from ..preflight import check_scenario
    from ..scenario import field_docs, load_scenario, parse_override

    w = sys.stdout.write
    if args.action == "keys":
        for key, default, doc in field_docs():
            w(f"{key} = {default}\n    {' '.join(doc.split())}\n")
        return 0
    if not args.files:
        raise UserError(f"scenario {args.action} needs at least one file")
    overrides = dict(parse_override(s) for s in args.set)
    for f in args.files:
        s = load_scenario(f, overrides)
        if args.action == "check":
            est = check_scenario(s)
            w(
                f"{f}: ok ({s.name}, scene {s.scene.source}:{s.scene.preset if s.scene.source == 'preset' else s.scene.path}, hash {s.content_hash()})\n"
            )
            w(f"  {est.line()}\n")
        else:
            w(f"# {f}, resolved (content hash {s.content_hash()})\n")
            w(tomli_w.dumps(_drop_empty(s.to_dict())))
    return 0


def _drop_empty(d):
    """TOML has no null; drop None values (there are none today, but keep show total)."""
    if isinstance(d, dict):
        return {k: _drop_empty(v) for k, v in d.items() if v is not None}
    if isinstance(d, list):
        return [_drop_empty(v) for v in d]
    return d
