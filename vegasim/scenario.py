"""Scenario files: what to simulate, parsed into frozen, validated records.

A scenario is a TOML file with one table per stage of the data flow (docs/architecture.md): ``[scene]``,
``[render]``, ``[viewpoint]``, ``[network]``, ``[encoder]``, ``[device]``, ``[player]``,
``[output]``. Every key has a default, so the smallest scenario names only its scene. Unknown
keys, wrong types, out-of-range values and missing files are :class:`UserError` s naming the
file, the key path and what was expected, in one line. Every number must be finite and lie
in a range the code can represent (:mod:`vegasim.limits`); whether a whole run fits this
machine (memory, simulated time) is :mod:`vegasim.preflight`'s question, asked by
``vegasim scenario check`` and before every run.

Relative paths are resolved against the scenario file's folder first and then against the
project root (where ``traces/`` and ``scenarios/`` live), so that the shipped scenarios can
say ``traces/orbit.csv``. A bare name without a suffix that matches a shipped scenario
(``quickstart``) may be given wherever a scenario path is expected.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    Field,
    ValidationError,
)

from .errors import UserError
from .scenario_tables import (
    DeviceConfig,
    EncoderConfig,
    NetworkConfig,
    OutputConfig,
    PlayerConfig,
    RenderConfig,
    SceneConfig,
    ViewpointConfig,
    _Section,
)

PROJECT_ROOT = Path(__file__).resolve().parent.parent
SCENARIO_DIR = PROJECT_ROOT / "scenarios"
TRACE_DIR = PROJECT_ROOT / "traces"


class Scenario(_Section):
    """A whole scenario: one table per stage."""

    name: str = ""
    """Scenario name; defaults to the file's stem."""
    description: str = ""
    """One line saying what the scenario is for."""
    seed: Annotated[int, Field(ge=0, le=(1 << 63) - 1)] = 0
    """Seed of the run: latency jitter, the random policy, viewpoint generators; and of the
    scene and the encoder where ``scene.seed`` and ``encoder.seed`` are not set."""
    scene: SceneConfig = SceneConfig()
    render: RenderConfig = RenderConfig()
    viewpoint: ViewpointConfig = ViewpointConfig()
    network: NetworkConfig = NetworkConfig()
    encoder: EncoderConfig = EncoderConfig()
    device: DeviceConfig = DeviceConfig()
    player: PlayerConfig = PlayerConfig()
    output: OutputConfig = OutputConfig()
    source_file: str = Field(default="", exclude=True)
    """Where the scenario was read from (set by the loader)."""

    # -- derived ---------------------------------------------------------------------------
    @property
    def scene_seed(self) -> int:
        """The seed the scene is built with (``scene.seed``, else ``seed``)."""
        return self.seed if self.scene.seed is None else self.scene.seed

    @property
    def encoder_seed(self) -> int:
        """The seed the stream is encoded with (``encoder.seed``, else ``seed``)."""
        return self.seed if self.encoder.seed is None else self.encoder.seed

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved scenario as plain data (defaults filled in)."""
        return self.model_dump(mode="json")

    def content_hash(self) -> str:
        """A short hash of everything that determines a run's outputs."""
        blob = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def resolve_path(self, value: str, key: str, kind: str | None = None) -> Path:
        """Resolve a path-valued key (see the module docstring); a missing file, or a folder
        where a file is meant (``kind``, :func:`resolve_path`), is a :class:`UserError` naming
        the scenario file and the key."""
        return resolve_path(value, key, Path(self.source_file) if self.source_file else None, kind)

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """A copy with dotted-key overrides applied (``{"player.policy": "random"}``), validated."""
        data = self.to_dict()
        for dotted, value in overrides.items():
            _set_dotted(data, dotted, value)
        return _validate(data, self.source_file or "<overrides>")


# -- loading -----------------------------------------------------------------------------
def find_scenario(name_or_path: str | Path) -> Path:
    """A path to a scenario file: the path itself, or a shipped scenario's name."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    if p.suffix == "" and (SCENARIO_DIR / f"{p.name}.toml").exists():
        return SCENARIO_DIR / f"{p.name}.toml"  # even beside a folder of that name (a run's --out)
    if p.is_dir():
        raise UserError("is a folder, not a scenario file", where=str(p))
    if p.exists():
        return p  # a pipe or device (process substitution): read as it is
    shipped = ", ".join(sorted(f.stem for f in SCENARIO_DIR.glob("*.toml")))
    raise UserError(f"no such scenario file (shipped scenarios: {shipped})", where=str(p))


def load_scenario(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read, validate and resolve a scenario file (defaults filled, paths checked)."""
    path = find_scenario(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"not valid TOML ({e})", where=str(path)) from None
    except UnicodeDecodeError:
        raise UserError("not a text file", where=str(path)) from None
    except OSError as e:
        raise UserError(f"cannot read ({e.strerror or e})", where=str(path)) from None
    data.setdefault("name", path.stem)
    for dotted, value in (overrides or {}).items():
        _set_dotted(data, dotted, value)
    data["source_file"] = str(path)
    scenario = _validate(data, str(path))
    check_files(scenario)
    return scenario


PATH_KINDS: dict[str, str] = {
    "scene.labels": "file", "viewpoint.trace": "file", "network.trace": "file", "device.name": "file",
}  # fmt: skip
"""Whether each path-valued key names a file or a folder (``scene.path`` depends on the source)."""


def check_files(s: Scenario) -> None:
    """Every file a scenario names must exist and be a file (or a folder where one is meant);
    raises :class:`UserError` otherwise."""
    if s.scene.source != "preset":
        kind = "folder" if s.scene.source == "ply-sequence" else "file"
        s.resolve_path(s.scene.path, "scene.path", kind=kind)
    if s.scene.labels:
        s.resolve_path(s.scene.labels, "scene.labels")
    if s.viewpoint.trace:
        s.resolve_path(s.viewpoint.trace, "viewpoint.trace")
    s.resolve_path(s.network.trace, "network.trace")
    if s.device.name.endswith(".toml"):
        s.resolve_path(s.device.name, "device.name")


def resolve_path(value: str, key: str, scenario_file: Path | None, kind: str | None = None) -> Path:
    """Resolve ``value`` against the scenario's folder, the working directory, then the
    project root. ``kind`` (``"file"`` or ``"folder"``; default: :data:`PATH_KINDS`) is what
    the key must name: the wrong one is a :class:`UserError` as a missing path is."""
    where = f"{scenario_file}: {key}" if scenario_file else key
    if not value.strip():
        raise UserError("empty path", where=where)
    p = Path(value).expanduser()
    candidates = [p] if p.is_absolute() else []
    if not p.is_absolute():
        if scenario_file is not None:
            candidates.append(scenario_file.parent / p)
        candidates += [Path.cwd() / p, PROJECT_ROOT / p]
    kind = kind or PATH_KINDS.get(key)
    for c in candidates:
        if c.exists():
            if kind == "file" and not c.is_file():
                raise UserError(
                    f"{value} is {'a folder' if c.is_dir() else 'not a regular file'}, "
                    "expected a file",
                    where=where,
                )
            if kind == "folder" and not c.is_dir():
                raise UserError(f"{value} is a file, expected a folder", where=where)
            return c
    raise UserError(f"file not found: {value}", where=where)


_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


def parse_override(text: str) -> tuple[str, Any]:
    """``key.path=value`` from the command line; the value is read as TOML when it parses
    (numbers, booleans, arrays, quoted strings) and as a bare string otherwise. A missing or
    malformed key is a :class:`UserError` quoting the whole argument."""
    if "=" not in text:
        raise UserError(f"expected key=value, got {text!r}", where="--set")
    key, raw = (part.strip() for part in text.split("=", 1))
    if not key:
        raise UserError(
            f"no key before '=' in {text!r} (expected key.path=value; "
            "`vegasim scenario keys` lists them)",
            where="--set",
        )
    if not _KEY.fullmatch(key):
        raise UserError(
            f"{key!r} is not a key path like player.policy (in {text!r})", where="--set"
        )
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def _set_dotted(data: dict, dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = data
    for k in keys[:-1]:
        node = node.setdefault(k, {})
        if not isinstance(node, dict):
            raise UserError(f"{k} is not a table", where=dotted)
    node[keys[-1]] = value


def _validate(data: dict, where: str) -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        raise UserError(_one_line(e), where=where) from None


def _one_line(e: ValidationError) -> str:
    """The first validation error as ``key.path: what was expected (got X)``."""
    errs = e.errors(include_url=False)
    err = errs[0]
    loc = ".".join(str(x) for x in err["loc"] if not str(x).startswith("function-"))
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    got = err.get("input")
    text = f"{loc}: {msg}" if loc else msg
    if err["type"] != "extra_forbidden" and not isinstance(got, dict) and got is not None:
        text += f" (got {got!r})"
    more = len(errs) - 1
    return text + (f" (and {more} more error{'s' if more > 1 else ''})" if more else "")


def field_docs(model: type[BaseModel] = Scenario, prefix: str = "") -> list[tuple[str, str, str]]:
    """(key path, default, description) for every key: the scenario reference's source."""
    rows: list[tuple[str, str, str]] = []
    for name, f in model.model_fields.items():
        if f.exclude:
            continue
        ann = f.annotation
        if isinstance(ann, type) and issubclass(ann, _Section):
            rows += field_docs(ann, f"{prefix}{name}.")
            continue
        default = f.get_default(call_default_factory=True)
        doc = f.description or ""
        rng = _range_text(f.metadata)
        rows.append(
            (
                f"{prefix}{name}",
                json.dumps(default, default=str),
                f"{doc} Range {rng}." if rng else doc,
            )
        )
    return rows


def _range_text(metadata: list[Any]) -> str:
    """A field's numeric bounds in interval notation (``[0, 60000]``, ``(0, 1]``), or ""."""
    lo = hi = None
    lo_open = hi_open = False
    for m in metadata:
        for attr, is_lo, is_open in (
            ("ge", True, False),
            ("gt", True, True),
            ("le", False, False),
            ("lt", False, True),
        ):
            v = getattr(m, attr, None)
            if v is None:
                continue
            if is_lo:
                lo, lo_open = v, is_open
            else:
                hi, hi_open = v, is_open
    if lo is None and hi is None:
        return ""
    num = lambda v: f"{v:,}" if isinstance(v, int) else f"{v:g}"  # noqa: E731
    left = "(-inf" if lo is None else ("(" if lo_open else "[") + num(lo)
    right = "inf)" if hi is None else num(hi) + (")" if hi_open else "]")
    return f"{left}, {right}"
