"""A small reader of docker-compose.yml for the tests: the services, their commands and the
environment each container gets (env_file entries, then `environment:`, with ${VAR:-default}
interpolation), resolved the way docker compose does for the features this file uses."""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

_VAR = re.compile(r"\$\$|\$\{(?P<braced>[A-Za-z_][A-Za-z0-9_]*)(?P<op>:?-)?(?P<default>[^}]*)\}")


def interpolate(text: str, env: dict[str, str]) -> str:
    """Compose interpolation: ``${X}``, ``${X:-default}``, ``${X-default}``, ``$$`` -> ``$``."""

    def sub(m: re.Match[str]) -> str:
        if m.group(0) == "$$":
            return "$"
        name, op, default = m.group("braced"), m.group("op"), m.group("default")
        value = env.get(name)
        if op == ":-" and not value:
            return default
        if op == "-" and value is None:
            return default
        return value or ""

    return _VAR.sub(sub, text)


def variables(text: str) -> dict[str, str | None]:
    """The ${...} variables a compose file reads, with their inline default (None if none)."""
    found: dict[str, str | None] = {}
    for m in _VAR.finditer(text):
        if m.group(0) != "$$":
            found[m.group("braced")] = m.group("default") if m.group("op") else None
    return found


def read_env_file(path: Path) -> dict[str, str]:
    """KEY=VALUE lines; blank lines and # comments skipped; surrounding quotes removed."""
    out: dict[str, str] = {}
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition("=")
        if not sep:
            raise ValueError(f"{path}: not KEY=VALUE: {raw!r}")
        value = value.strip()
        if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"":
            value = value[1:-1]
        out[key.strip()] = value
    return out


@dataclass
class Service:
    name: str
    command: list[str]
    environment: dict[str, str]
    env_files: list[Path]
    own_environment: dict[str, str]
    healthcheck: list[str] | None
    image: str
    profiles: list[str] = field(default_factory=list)
    raw: dict[str, Any] = field(default_factory=dict)


def _raw(path: Path, shell_env: dict[str, str]) -> dict[str, Any]:
    # Interpolated before parsing: '$$' becomes the single '$' the container's shell sees.
    doc = yaml.safe_load(interpolate(path.read_text(), shell_env))
    return dict(doc.get("services", {}))


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """Compose's merge of an override into a service: environment by key, volumes by target,
    everything else replaced."""
    out = dict(base)
    for key, value in over.items():
        if key == "environment":
            out[key] = {**_env_dict(base.get(key)), **_env_dict(value)}
        elif key == "volumes":
            merged = {v.split(":")[1]: v for v in base.get(key, [])}
            merged.update({v.split(":")[1]: v for v in value})
            out[key] = list(merged.values())
        else:
            out[key] = value
    return out


def _env_dict(value: Any) -> dict[str, str]:
    if not value:
        return {}
    if isinstance(value, list):
        return dict(item.split("=", 1) for item in value)
    return {k: str(v) for k, v in value.items()}


def load(path: Path, shell_env: dict[str, str] | None = None) -> dict[str, Service]:
    """Every service of one compose file, resolved (YAML merge keys included)."""
    return load_many([path], shell_env)


def load_many(paths: list[Path], shell_env: dict[str, str] | None = None) -> dict[str, Service]:
    """A base compose file with overrides merged on top, as `docker compose -f a -f b` does;
    relative paths are relative to the first file's directory."""
    shell = dict(shell_env or {})
    specs: dict[str, dict[str, Any]] = {}
    for path in paths:
        for name, spec in _raw(path, shell).items():
            specs[name] = _merge(specs.get(name, {}), spec)
    base = paths[0].parent
    services: dict[str, Service] = {}
    for name, spec in specs.items():
        env_files = [
            base / (f if isinstance(f, str) else f["path"]) for f in spec.get("env_file", [])
        ]
        env: dict[str, str] = {}
        for f in env_files:
            env.update(read_env_file(f))
        own = _env_dict(spec.get("environment"))
        env.update(own)
        hc = spec.get("healthcheck", {}).get("test")
        services[name] = Service(
            name=name,
            command=[str(c) for c in spec.get("command", [])],
            environment=env,
            env_files=env_files,
            own_environment=own,
            healthcheck=[str(c) for c in hc] if hc else None,
            image=str(spec.get("image", "")),
            profiles=list(spec.get("profiles", [])),
            raw=spec,
        )
    return services


def compose_cli() -> list[str] | None:
    """``docker compose`` (plugin) or a ``docker-compose`` v2 binary, if one is installed."""
    if shutil.which("docker"):
        probe = subprocess.run(
            ["docker", "compose", "version"], capture_output=True, text=True, timeout=30
        )
        if probe.returncode == 0:
            return ["docker", "compose"]
    binary = shutil.which("docker-compose")
    if binary:
        probe = subprocess.run([binary, "version"], capture_output=True, text=True, timeout=30)
        if probe.returncode == 0 and "v2." in probe.stdout:
            return [binary]
    return None
