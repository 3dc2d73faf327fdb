"""Scene YAML files → :class:`~soft_gripper.core.scene.Scene`, with file/key/value errors.

Scenes are looked up by path, or by bare name in the package's
``config/scenes/`` (``table2`` → ``config/scenes/table2.yaml``), both in a
source checkout and in an installed share directory.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from ..core.scene import Scene, SceneError, scene_from_dict

DEFAULT_SCENE = "table2"


def config_dir() -> Path:
    """The package's ``config`` directory (source tree, ament share, or pip data)."""
    here = Path(__file__).resolve().parent.parent
    candidates = [here.parent / "config"]
    prefix_env = os.environ.get("AMENT_PREFIX_PATH", "")
    for prefix in [p for p in prefix_env.split(os.pathsep) if p]:
        candidates.append(Path(prefix) / "share" / "soft_gripper" / "config")
    import sys

    candidates.append(Path(sys.prefix) / "share" / "soft_gripper" / "config")
    for c in candidates:
        if (c / "scenes").is_dir():
            return c
    raise FileNotFoundError(
        "soft_gripper's config directory was not found (looked in "
        + ", ".join(str(c) for c in candidates)
        + ")"
    )


def resolve_scene_path(name_or_path: str | os.PathLike | None) -> Path:
    """Path of a scene given a file path or a bare name (default ``table2``)."""
    if name_or_path is None or name_or_path == "":
        name_or_path = DEFAULT_SCENE
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise FileNotFoundError(f"scene file {str(p)!r} does not exist")
        return p
    base = config_dir() / "scenes"
    for cand in (base / f"{p}.yaml", base / "hard" / f"{p}.yaml"):
        if cand.is_file():
            return cand
    known = sorted(x.stem for x in base.glob("*.yaml"))
    raise FileNotFoundError(
        f"scene {str(name_or_path)!r} is neither a file nor a scene of "
        f"{base} (known: {', '.join(known)})"
    )


def load_yaml(path: Path) -> dict:
    """Parse a YAML mapping, naming the file in every error."""
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise SceneError(str(path), "<file>", None, f"cannot be read: {e.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise SceneError(str(path), "<yaml>", None, f"is not valid YAML: {e}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SceneError(str(path), "<top>", type(data).__name__, "must be a mapping")
    return data


def load_scene(name_or_path: str | os.PathLike | None = None) -> Scene:
    """Load and validate a scene (default: the Table II scene).

    Raises
    ------
    FileNotFoundError
        No such file or scene name.
    SceneError
        The file is empty, not valid YAML, or a key/value is refused; the message
        names the file, the key and the value.
    """
    path = resolve_scene_path(name_or_path)
    data = load_yaml(path)
    if not data:
        # an empty mapping would silently be the Table II defaults: a file the user meant to
        # fill in (or truncated) must not run as a different scene
        raise SceneError(
            str(path),
            "<top>",
            None,
            "the file is empty: a scene file must set at least one key "
            "(e.g. name: table2 for the Table II defaults)",
        )
    return scene_from_dict(data, source=str(path))
