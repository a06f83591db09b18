"""Load the robot configuration: defaults, a TOML file, command-line overrides.

The effective value of every key comes from one of three places, and
:meth:`Config.origin` says which: the registered default, a line of the
configuration file, or a command-line option (``--sim``, ``--map``).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from labbot_core.config.schema import Key, Section, registry, to_si
from labbot_core.errors import ConfigError, InputError, Problem
from labbot_core.tomlsource import TomlSource, load_toml

__all__ = ["Config", "Setting", "load_config"]


@dataclass(frozen=True)
class Setting:
    """One effective key: its declaration, the value in file units, where it came from."""

    section: str
    key: Key
    value: Any
    origin: str

    @property
    def dotted(self) -> str:
        return f"{self.section}.{self.key.name}"

    @property
    def si(self) -> Any:
        return to_si(self.key, self.value)


class SectionView(Mapping[str, Any]):
    """Read-only view of one section in program units (radians for angles)."""

    def __init__(self, settings: Mapping[str, Setting]) -> None:
        self._settings = settings

    def __getitem__(self, name: str) -> Any:
        return self._settings[name].si

    def __getattr__(self, name: str) -> Any:
        try:
            return self._settings[name].si
        except KeyError:
            raise AttributeError(name) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._settings)

    def __len__(self) -> int:
        return len(self._settings)


class Config:
    """The effective robot configuration."""

    def __init__(self, settings: dict[str, dict[str, Setting]], file: Path | None) -> None:
        self._settings = settings
        self.file = file

    def __getitem__(self, dotted: str) -> Any:
        """Value in program units: ``config["limits.max_speed"]``."""
        return self.setting(dotted).si

    def setting(self, dotted: str) -> Setting:
        section, _, key = dotted.rpartition(".")
        try:
            return self._settings[section][key]
        except KeyError:
            raise KeyError(f"no configuration key {dotted}") from None

    def section(self, name: str) -> SectionView:
        return SectionView(MappingProxyType(self._settings[name]))

    def origin(self, dotted: str) -> str:
        return self.setting(dotted).origin

    def settings(self) -> Iterator[Setting]:
        for name in sorted(self._settings):
            yield from self._settings[name].values()

    @property
    def simulated(self) -> bool:
        """True when every hardware seam uses its simulated implementation."""
        return all(s.value == "sim" for s in self.settings() if s.key.seam)


def _import_sections() -> None:
    # Each part registers its section when imported; import them all so that
    # the schema is complete before a file is checked.
    from labbot_core.config import sections  # noqa: F401


def _check_file(src: TomlSource, sections: Mapping[str, Section],
                settings: dict[str, dict[str, Setting]], problems: list[Problem]) -> None:
    base = Path(src.file).resolve().parent

    def walk(table: Mapping[str, Any], prefix: tuple[str, ...]) -> None:
        for name, value in table.items():
            path = (*prefix, name)
            dotted = ".".join(path)
            if dotted in sections:
                if not isinstance(value, dict):
                    problems.append(src.problem(path, f"[{dotted}] must be a table"))
                    continue
                section = sections[dotted]
                for key_name, key_value in value.items():
                    if isinstance(key_value, dict) and f"{dotted}.{key_name}" in sections:
                        walk({key_name: key_value}, path)
                        continue
                    key = section.keys.get(key_name)
                    kpath = (*path, key_name)
                    if key is None:
                        known = ", ".join(sorted(section.keys)) or "none"
                        problems.append(src.problem(
                            kpath, f"unknown key '{key_name}' in [{dotted}] (known: {known})"))
                        continue
                    err = key.check(key_value)
                    if err is not None:
                        problems.append(src.problem(kpath, f"{dotted}.{key_name}: {err}"))
                        continue
                    if key.kind == "path":
                        try:
                            resolved = (base / key_value).resolve()
                            exists = resolved.exists()
                        except (OSError, ValueError) as exc:  # a NUL byte, a name too long
                            problems.append(src.problem(
                                kpath, f"{dotted}.{key_name}: not a usable file name "
                                f"{key_value!r} ({exc})"))
                            continue
                        if not exists:
                            problems.append(src.problem(
                                kpath, f"{dotted}.{key_name}: no such file {resolved}"))
                            continue
                        key_value = str(resolved)
                    settings[dotted][key_name] = Setting(
                        dotted, key, key_value, f"{src.file}:{src.line(*kpath)}")
            elif isinstance(value, dict) and any(s.startswith(dotted + ".") for s in sections):
                walk(value, path)
            else:
                known = ", ".join(sorted({s.split(".")[0] for s in sections}))
                problems.append(src.problem(
                    path, f"unknown section or key '{dotted}' (sections: {known})"))

    walk(src.data, ())


def load_config(file: str | Path | None = None, *, sim: bool = False,
                map_file: str | Path | None = None,
                overrides: Mapping[str, Any] | None = None) -> Config:
    """Build the effective configuration.

    ``file`` is a robot configuration in TOML (none: defaults only). ``sim``
    forces every hardware seam to its simulated implementation, ``map_file``
    replaces the map. ``overrides`` maps dotted keys to values in file units
    (used by command-line options and tests); each is validated like a file
    value. Every problem is collected and raised together as
    :class:`ConfigError`.
    """
    _import_sections()
    sections = registry.sections
    settings: dict[str, dict[str, Setting]] = {
        name: {k: Setting(name, key, key.default, "default") for k, key in s.keys.items()}
        for name, s in sections.items()
    }
    problems: list[Problem] = []
    path = Path(file) if file is not None else None
    if path is not None:
        try:
            src = load_toml(path)
        except InputError as exc:  # unreadable file or TOML syntax
            raise ConfigError(exc.problems) from None
        _check_file(src, sections, settings, problems)
    for dotted, value in (overrides or {}).items():
        section, _, key_name = dotted.rpartition(".")
        key = sections[section].keys.get(key_name) if section in sections else None
        if key is None:
            problems.append(Problem("<command line>", None, f"unknown key {dotted}"))
            continue
        err = key.check(value)
        if err is not None:
            problems.append(Problem("<command line>", None, f"{dotted}: {err}"))
            continue
        settings[section][key_name] = Setting(section, key, value, "command line")
    if map_file is not None:
        key = sections["robot"].keys["map"]
        settings["robot"]["map"] = Setting("robot", key, str(Path(map_file).resolve()), "--map")
    if sim:
        for name, keys in settings.items():
            for key_name, setting in keys.items():
                if setting.key.seam:
                    keys[key_name] = Setting(name, setting.key, "sim", "--sim")
    if problems:
        raise ConfigError(problems)
    return Config(settings, path)
