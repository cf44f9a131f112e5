"""docker-compose.yml, its overrides, deploy/env/ and the image, checked without a docker engine:
the Compose specification's schema, `docker compose config` when the CLI is installed, the
services and settings it names, and the start commands."""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import compose_model
import pytest
import zenoh
from anytimefusion.runtime.settings import CommonSettings
from deploy_support import DEPLOY, REPO, ZENOH_DIR

COMPOSE = REPO / "docker-compose.yml"
SECURE = DEPLOY / "compose" / "secure.yml"
SHORE = DEPLOY / "compose" / "shore.yml"
ENV_DIR = DEPLOY / "env"


@pytest.fixture(scope="module")
def services() -> dict[str, compose_model.Service]:
    return compose_model.load(COMPOSE)


def app_services(services: dict[str, compose_model.Service]) -> dict[str, compose_model.Service]:
    """The AnytimeFusion services (everything but the router)."""
    return {n: s for n, s in services.items() if s.image != services["router"].image}


# ----------------------------------------------------------------------------- schema, CLI


@pytest.mark.parametrize("path", [COMPOSE, SECURE, SHORE], ids=lambda p: p.name)
def test_validates_against_compose_spec(path: Path) -> None:
    """check-jsonschema ships the Compose specification's schema (vendor.compose-spec)."""
    result = subprocess.run(
        [sys.executable, "-m", "check_jsonschema", "--builtin-schema", "vendor.compose-spec",
         str(path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr


CLI_CASES = {
    "base": ["-f", str(COMPOSE)],
    "hotswap": ["-f", str(COMPOSE), "--profile", "hotswap"],
    "secure": ["-f", str(COMPOSE), "-f", str(SECURE), "--profile", "hotswap"],
    "shore": ["-f", str(SHORE)],
}


@pytest.mark.parametrize("case", sorted(CLI_CASES))
def test_docker_compose_config(case: str) -> None:
    """`docker compose config` parses and checks the files fully; it needs no engine."""
    cli = compose_model.compose_cli()
    if cli is None:
        pytest.skip("no docker compose v2 CLI (plugin or docker-compose binary) installed")
    result = subprocess.run(
        [*cli, *CLI_CASES[case], "config", "--quiet"],
        capture_output=True, text=True, timeout=120, cwd=REPO,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr


def test_reader_agrees_with_docker_compose(services: dict[str, compose_model.Service]) -> None:
    """The tests' own reader gives each container the command and environment compose does."""
    cli = compose_model.compose_cli()
    if cli is None:
        pytest.skip("no docker compose v2 CLI installed to compare with")
    env = {k: v for k, v in os.environ.items() if not k.startswith("AF_")}
    out = subprocess.run(
        [*cli, "-f", str(COMPOSE), "--profile", "hotswap", "config", "--format", "json"],
        capture_output=True, text=True, timeout=120, cwd=REPO, env=env, check=True,
    ).stdout  # fmt: skip
    resolved = json.loads(out)["services"]
    assert set(resolved) == set(services)
    for name, svc in services.items():
        assert resolved[name].get("command", []) == svc.command, name
        assert resolved[name].get("environment", {}) == svc.environment, name
        test = resolved[name].get("healthcheck", {}).get("test")
        if svc.healthcheck:
            # compose prints '$' in its output as '$$' again
            assert [t.replace("$$", "$") for t in test] == svc.healthcheck, name


# ----------------------------------------------------------------------------- the router


def test_router_image_matches_python_binding(services: dict[str, compose_model.Service]) -> None:
    binding = importlib.metadata.version("eclipse-zenoh")
    assert services["router"].image == f"eclipse/zenoh:{binding}"
    shore = compose_model.load(SHORE)
    assert shore["shore-router"].image == f"eclipse/zenoh:{binding}"


def test_router_runs_the_mounted_config(services: dict[str, compose_model.Service]) -> None:
    router = services["router"].raw
    assert router["command"] == ["-c", "/etc/zenoh/router.json5"]
    assert "./deploy/zenoh/router.json5:/etc/zenoh/router.json5:ro" in router["volumes"]
    config = zenoh.Config.from_file(str(ZENOH_DIR / "router.json5"))
    assert json.loads(config.get_json("mode")) == "router"
    assert json.loads(config.get_json("listen/endpoints")) == ["tcp/0.0.0.0:7447"]
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False


@pytest.mark.parametrize("path", sorted(ZENOH_DIR.glob("*.json5")), ids=lambda p: p.name)
def test_zenoh_configs_parse(path: Path) -> None:
    """zenoh rejects unknown keys, so a typo in a committed config fails here."""
    zenoh.Config.from_file(str(path))


# ----------------------------------------------------------------------------- the clients


def test_clients_connect_explicitly_and_retry(services: dict[str, compose_model.Service]) -> None:
    client = zenoh.Config.from_file(str(ZENOH_DIR / "client.json5"))
    assert json.loads(client.get_json("mode")) == "client"
    assert json.loads(client.get_json("connect/endpoints")) == ["tcp/router:7447"]
    assert json.loads(client.get_json("connect/timeout_ms")) == -1
    assert json.loads(client.get_json("scouting/multicast/enabled")) is False
    for name, svc in app_services(services).items():
        assert svc.environment["AF_CONNECT"] == "tcp/router:7447", name
        target = svc.environment["AF_ZENOH_CONFIG"]
        assert f"./deploy/zenoh/client.json5:{target}:ro" in svc.raw["volumes"], name
        assert svc.raw["restart"] == "unless-stopped", name
        assert "router" in svc.raw["depends_on"], name


def test_secure_override_gives_each_service_its_identity() -> None:
    secure = compose_model.load(SECURE)  # partial file: only what it changes
    for name, svc in secure.items():
        if name == "router":
            assert svc.raw["command"] == ["-c", "/etc/zenoh/router-secure.json5"]
            continue
        user = "calibration" if name == "calibration-next" else name
        assert svc.own_environment == {
            "AF_CONNECT": "tls/router:7447",
            "AF_ZENOH_CONFIG": f"/etc/anytimefusion/secrets/clients/{user}.json5",
        }
    assert set(secure) == set(compose_model.load(COMPOSE))


# ----------------------------------------------------------------------------- services


def test_every_compose_service_exists_or_is_pending(
    services: dict[str, compose_model.Service],
) -> None:
    for name, svc in app_services(services).items():
        module = svc.command[0]
        assert re.fullmatch(r"[a-z][a-z0-9_]*", module), (name, svc.command)
        if name != "calibration-next":
            assert module == name, "one name per service: compose service = module"
        main = REPO / "services" / module / "__main__.py"
        assert main.is_file(), f"services/{module}/__main__.py is missing"


def test_healthchecks_ask_for_the_service_token(
    services: dict[str, compose_model.Service],
) -> None:
    for name, svc in app_services(services).items():
        assert svc.healthcheck == [
            "CMD-SHELL",
            f'anytimefusion health {svc.command[0]} --connect "${{AF_CONNECT}}"',
        ], name


def test_store_keeps_its_database_on_a_named_volume(
    services: dict[str, compose_model.Service],
) -> None:
    store = services["store"]
    assert store.environment["AF_STORE_DB"] == "/data/store.sqlite"
    assert "store-data:/data" in store.raw["volumes"]
    assert "store-data" in (compose_model.yaml.safe_load(COMPOSE.read_text())["volumes"])


def test_sources_are_selectable(services: dict[str, compose_model.Service]) -> None:
    """AF_INGEST_SOURCE picks one of deploy/ingest/*.yaml; each is a valid ingest settings file."""
    ingest = services["ingest"]
    settings_file = "AF_INGEST_SETTINGS_FILE"
    assert ingest.environment[settings_file] == "/etc/anytimefusion/ingest/recording.yaml"
    for source in ("live", "simulator"):
        env = compose_model.load(COMPOSE, {"AF_INGEST_SOURCE": source})["ingest"].environment
        assert env[settings_file] == f"/etc/anytimefusion/ingest/{source}.yaml"
    assert "./deploy/ingest:/etc/anytimefusion/ingest:ro" in ingest.raw["volumes"]
    recording_mounts = [v for v in ingest.raw["volumes"] if v.endswith(":/recording:ro")]
    assert recording_mounts == ["./data/recording:/recording:ro"]
    assert services["calibration-next"].profiles == ["hotswap"]
    assert services["calibration-next"].command == services["calibration"].command
    sources = sorted(p.stem for p in (DEPLOY / "ingest").glob("*.yaml"))
    assert sources == ["live", "recording", "simulator"]
    cls = _settings_class("ingest")
    assert cls is not None, "services/ingest has no settings class"
    for source in sources:
        path = DEPLOY / "ingest" / f"{source}.yaml"
        keys = set(compose_model.yaml.safe_load(path.read_text()))
        assert keys <= set(cls.model_fields), (source, keys - set(cls.model_fields))
        with _environment({settings_file: str(path)}):
            loaded = cls()
        assert (loaded.recording is not None) == (source == "recording"), source
        assert loaded.exit_when_done is False


# ----------------------------------------------------------------------------- settings


def documented_env() -> dict[str, dict[str, str]]:
    return {p.stem: compose_model.read_env_file(p) for p in sorted(ENV_DIR.glob("*.env"))}


def test_every_variable_compose_sets_is_documented(
    services: dict[str, compose_model.Service],
) -> None:
    docs = documented_env()
    known = {k for values in docs.values() for k in values}
    for name, svc in services.items():
        for f in svc.env_files:
            assert f.parent == ENV_DIR and f.is_file(), (name, f)
        for key in svc.own_environment:
            assert key in known, f"{name} sets {key}, which no deploy/env/*.env documents"
    # ${...} read by compose itself: documented in compose.env with the same default
    for path in (COMPOSE, SHORE):
        for var, default in compose_model.variables(path.read_text()).items():
            if var == "AF_CONNECT":  # the container's own variable, in a healthcheck ($$)
                continue
            if var == "AF_SHORE_PUBLISH":
                assert default == "7447"
                continue
            assert var in docs["compose"], f"{path.name} reads ${{{var}}}: not in compose.env"
            assert docs["compose"][var] == default, var
            if var in docs.get("ingest", {}):
                assert docs["ingest"][var] == default, var


@contextlib.contextmanager
def _environment(env: dict[str, str]) -> Iterator[None]:
    """os.environ holding exactly the non-AF_ variables plus env, for a settings class."""
    saved = dict(os.environ)
    try:
        for key in [k for k in os.environ if k.startswith("AF_")]:
            del os.environ[key]
        os.environ.update(env)
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def _settings_class(module: str) -> type[CommonSettings] | None:
    for sub in ("app", "settings", "__main__"):
        try:
            mod = importlib.import_module(f"services.{module}.{sub}")
        except ImportError:
            continue
        prefix = f"AF_{module.upper()}_"
        for value in vars(mod).values():
            if isinstance(value, type) and issubclass(value, CommonSettings):
                cls: type[CommonSettings] = value
                if cls.model_config.get("env_prefix") == prefix:
                    return cls
    return None


def test_env_files_name_real_settings(services: dict[str, compose_model.Service]) -> None:
    """Each AF_<SERVICE>_X in deploy/env/<service>.env is a field of that service's settings
    class, and the compose environment loads into it."""
    common_fields = {f.lower() for f in CommonSettings.model_fields}
    for key in documented_env()["common"]:
        assert key.startswith("AF_") and key[3:].lower() in common_fields, key
    checked = []
    for name, svc in app_services(services).items():
        module = svc.command[0]
        cls = _settings_class(module)
        assert cls is not None, f"services/{module}: no settings class with AF_{module.upper()}_"
        prefix = f"AF_{module.upper()}_"
        fields = {f.lower() for f in cls.model_fields}
        for key in svc.environment:
            if key.startswith(prefix) and key != f"{prefix}SETTINGS_FILE":
                assert key[len(prefix) :].lower() in fields, f"{key} is not a {cls.__name__} field"
        env = dict(svc.environment)
        if module == "ingest":  # the container path of its settings file, here in the repo
            env["AF_INGEST_SETTINGS_FILE"] = str(DEPLOY / "ingest" / "recording.yaml")
        with _environment(env):
            settings = cls()
        assert settings.connect == "tcp/router:7447"
        checked.append(name)
    assert "store" in checked


# ----------------------------------------------------------------------------- start commands


def test_entrypoint_runs_services_by_name(tmp_path: Path) -> None:
    """`docker run IMAGE <name>` execs `python -m services.<name>` for every service in the
    package; other words run as commands. A `python` shim records what would be exec'd."""
    shim = tmp_path / "python"
    shim.write_text(
        f'#!/bin/sh\nif [ "$1" = "-m" ]; then echo "exec python $*"; exit 0; fi\n'
        f'exec {sys.executable} "$@"\n'
    )
    shim.chmod(0o755)
    env = dict(os.environ, PATH=f"{tmp_path}:" + os.environ["PATH"])
    script = str(DEPLOY / "docker-entrypoint.sh")

    def run(*args: str) -> str:
        out = subprocess.run(["sh", script, *args], capture_output=True, text=True, env=env,
                             timeout=60, check=True)  # fmt: skip
        return out.stdout.strip()

    written = sorted(p.parent.name for p in (REPO / "services").glob("*/__main__.py"))
    assert "store" in written
    for name in written:
        assert run(name, "--flag") == f"exec python -m services.{name} --flag"
    assert run("echo", "plain", "command") == "plain command"
    assert run("--help").splitlines()[-1] == "services: " + " ".join(written)


def test_images_start_what_anytimefusion_up_starts(
    services: dict[str, compose_model.Service],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The entrypoint turns each compose command into `python -m services.<name>`; `anytimefusion
    up` starts its children with that same command, and every service it starts is in compose."""
    entry = (DEPLOY / "docker-entrypoint.sh").read_text()
    assert 'exec python -m "services.$name" "$@"' in entry
    up = importlib.import_module("anytimefusion.commands.up")
    supervisor = importlib.import_module("anytimefusion.commands.up.supervisor")
    started: list[list[str]] = []

    class FakePopen:
        def __init__(self, argv: list[str], **_: object) -> None:
            started.append(list(argv))

    monkeypatch.setattr(supervisor.subprocess, "Popen", FakePopen)
    compose_modules = {s.command[0] for s in app_services(services).values()}
    for name in [*up.SERVICES, "ingest"]:
        assert name in compose_modules, f"`up` starts {name}, which compose does not run"
        supervisor.Child(name, [], {}, tmp_path / f"{name}.log").start()
        # the image: `python` on the PATH; `up`: the running interpreter, through the launcher
        # that ties the child's life to `up` (its parent pid, then the module)
        launcher = [sys.executable, "-m", "anytimefusion.commands.up.child"]
        assert started[-1][:3] == launcher and started[-1][4:] == [f"services.{name}"]


def test_healthcheck_script_finds_the_service(tmp_path: Path) -> None:
    """af-healthcheck (the image's HEALTHCHECK) finds `python -m services.<name>` among the
    container's processes, as under `init: true`; run in a fresh PID namespace."""
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "anytimefusion").write_text('#!/bin/sh\necho "health-args: $*"\n')
    (fake / "anytimefusion").chmod(0o755)
    script = DEPLOY / "healthcheck.sh"
    # a process whose command line reads like `python -m services.probe`, as in a container
    service = f"{sys.executable} -c 'import time; time.sleep(30)' -m services.probe"
    inner = (
        f"{service} & sleep 0.3; AF_CONNECT=tcp/router:7447 PATH={fake}:$PATH sh {script}; kill %1"
    )
    probe = subprocess.run(["unshare", "--fork", "--pid", "--mount-proc", "true"],
                           capture_output=True, timeout=30)  # fmt: skip
    if probe.returncode != 0:
        pytest.skip("cannot make a PID namespace here (unshare needs root)")
    out = subprocess.run(
        ["unshare", "--fork", "--pid", "--mount-proc", "sh", "-c", inner],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert "health-args: health probe --connect tcp/router:7447" in out.stdout, out
    named = subprocess.run(
        ["sh", str(script)], capture_output=True, text=True, timeout=30,
        env=dict(os.environ, AF_SERVICE="fusion", PATH=f"{fake}:" + os.environ["PATH"]),
    )  # fmt: skip
    assert named.stdout.strip() == "health-args: health fusion --connect tcp/127.0.0.1:7447"
