"""Runs the services of docker-compose.yml as local processes, the way compose would start
them: each service's command through the image's entrypoint rule (`python -m services.<name>`),
its environment from the compose file and deploy/env/, the router from the mounted
router json5. Host names are mapped to loopback and bind mounts to host paths (a file that an
environment variable names, such as a Zenoh client config, is copied with the container paths
inside it mapped too). The router is zenohd when it is on the PATH, else a Python router."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import compose_model
from anytimefusion.runtime.procinfo import free_port
from deploy_support import REPO

ROUTER_PROC = Path(__file__).with_name("router_proc.py")


@dataclass
class Proc:
    name: str
    popen: subprocess.Popen[bytes]
    log: Path

    def alive(self) -> bool:
        return self.popen.poll() is None


@dataclass
class ComposeRun:
    """One compose project (base file plus overrides) run as processes under tmp."""

    tmp: Path
    files: list[Path]
    shell_env: dict[str, str] = field(default_factory=dict)
    #: named volume -> host directory (created under tmp)
    volumes: dict[str, Path] = field(default_factory=dict)
    #: host source of a bind mount -> the directory used instead (e.g. generated secrets)
    replace_sources: dict[str, Path] = field(default_factory=dict)
    #: extra environment per service, on top of compose's (test-only knobs, listed by callers)
    extra_env: dict[str, dict[str, str]] = field(default_factory=dict)
    #: extra environment for every service (e.g. AF_VESSEL for a second vessel)
    common_env: dict[str, str] = field(default_factory=dict)
    router_port: int = field(default_factory=free_port)
    procs: dict[str, Proc] = field(default_factory=dict)
    router_kind: str = ""

    def __post_init__(self) -> None:
        self.services = compose_model.load_many(self.files, self.shell_env)
        (self.tmp / "logs").mkdir(parents=True, exist_ok=True)
        (self.tmp / "mapped").mkdir(parents=True, exist_ok=True)

    # ------------------------------------------------------------------ mapping

    def mounts(self, name: str) -> list[tuple[str, Path]]:
        """(container path, host path) of a service's volumes, longest container path first."""
        out = []
        for spec in self.services[name].raw.get("volumes", []):
            source, target = spec.split(":")[:2]
            if source.startswith((".", "/")):
                base = self.files[0].parent  # compose: relative to the first file
                host = self.replace_sources.get(source) or (base / source).resolve()
            else:
                host = self.volumes.setdefault(source, self.tmp / "volumes" / source)
                host.mkdir(parents=True, exist_ok=True)
            out.append((target, Path(host)))
        return sorted(out, key=lambda m: -len(m[0]))

    def loopback_names(self, name: str) -> set[str]:
        """Host names a container resolves: compose services and its extra_hosts."""
        extra = {h.split(":", 1)[0] for h in self.services[name].raw.get("extra_hosts", [])}
        return set(self.services) | extra

    def map_text(self, name: str, text: str) -> str:
        for target, host in self.mounts(name):
            text = re.sub(rf"{re.escape(target)}(?=[/\"'\s,]|$)", str(host), text)
        return text

    def map_value(self, name: str, key: str, value: str) -> str:
        if key == "AF_CONNECT":
            scheme, _, rest = value.partition("/")
            host, _, _port = rest.rpartition(":")
            assert host in self.services, f"{name}: AF_CONNECT names no compose service: {value}"
            loop = "localhost" if scheme == "tls" else "127.0.0.1"  # the certificate's name
            return f"{scheme}/{loop}:{self.router_port}"
        if value in self.loopback_names(name):
            return "127.0.0.1"
        mapped = self.map_text(name, value)
        path = Path(mapped)
        if mapped != value and path.is_file() and path.suffix in {".json5", ".yaml", ".yml"}:
            copy = self.tmp / "mapped" / f"{name}-{path.name}"
            copy.write_text(self.map_text(name, path.read_text()))
            return str(copy)
        return mapped

    def environment(self, name: str) -> dict[str, str]:
        svc = self.services[name]
        env = {k: v for k, v in os.environ.items() if not k.startswith(("AF_", "ZENOH"))}
        for key, value in svc.environment.items():
            env[key] = self.map_value(name, key, value)
        env.update(self.common_env)
        env.update(self.extra_env.get(name, {}))
        env["PYTHONUNBUFFERED"] = "1"
        return env

    def command(self, name: str) -> list[str]:
        """What the image's entrypoint execs for this service's compose command."""
        cmd = self.services[name].command
        assert (REPO / "services" / cmd[0] / "__main__.py").is_file(), cmd
        return [sys.executable, "-m", f"services.{cmd[0]}", *cmd[1:]]

    # ------------------------------------------------------------------ processes

    def start_router(self, name: str = "router", connect: list[str] | None = None) -> None:
        svc = self.services[name]
        cmd = svc.command
        assert cmd[0] == "-c", cmd
        config = Path(self.map_value(name, "config", cmd[1]))
        scheme = "tls" if "tls/0.0.0.0" in config.read_text() else "tcp"
        listen = f"{scheme}/127.0.0.1:{self.router_port}"
        zenohd = shutil.which("zenohd")
        log = self.tmp / "logs" / f"{name}.log"
        out = log.open("wb")
        if zenohd:
            self.router_kind = "zenohd"
            argv = [zenohd, "-c", str(config), "--cfg", f'listen/endpoints:["{listen}"]']
            if connect:
                argv += ["--cfg", "connect/endpoints:" + json.dumps(connect)]
        else:
            self.router_kind = "python"
            argv = [sys.executable, str(ROUTER_PROC), str(config), listen, *(connect or [])]
        env = {k: v for k, v in os.environ.items() if not k.startswith("AF_")}
        env.update(svc.environment)
        popen = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, env=env)
        self.procs[name] = Proc(name, popen, log)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            if popen.poll() is not None:
                raise RuntimeError(f"router exited: {log.read_text()[-2000:]}")
            if _listening(self.router_port):
                return
            time.sleep(0.05)
        raise RuntimeError(f"router not listening: {log.read_text()[-2000:]}")

    def start(self, name: str) -> Proc:
        log = self.tmp / "logs" / f"{name}.log"
        out = log.open("ab")
        popen = subprocess.Popen(
            self.command(name),
            stdout=out,
            stderr=subprocess.STDOUT,
            env=self.environment(name),
            cwd=self.tmp,
        )
        self.procs[name] = Proc(name, popen, log)
        return self.procs[name]

    def healthcheck(self, name: str) -> subprocess.CompletedProcess[str]:
        """The compose healthcheck of a service, run with that service's environment."""
        test = self.services[name].healthcheck
        assert test is not None and test[0] == "CMD-SHELL", test
        return subprocess.run(
            ["sh", "-c", test[1]],
            env=self.environment(name),
            capture_output=True,
            text=True,
            timeout=60,
        )

    def healthcheck_until_healthy(
        self, name: str, start_period_s: float = 30.0
    ) -> subprocess.CompletedProcess[str]:
        """As docker does: failures inside the start period do not count; the first success
        makes the container healthy."""
        deadline = time.monotonic() + start_period_s
        while True:
            result = self.healthcheck(name)
            if result.returncode == 0 or time.monotonic() > deadline:
                return result
            time.sleep(1.0)

    def stop(self, name: str, sig: int = signal.SIGTERM, timeout_s: float = 10.0) -> int | None:
        proc = self.procs.pop(name, None)
        if proc is None or not proc.alive():
            return None if proc is None else proc.popen.returncode
        proc.popen.send_signal(sig)
        try:
            return proc.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.popen.kill()
            proc.popen.wait(5)
            return None

    def stop_all(self) -> None:
        """SIGTERM to every service at once (as `docker compose down`), then the router."""
        services = [n for n in self.procs if "router" not in n]
        for name in services:
            if self.procs[name].alive():
                self.procs[name].popen.send_signal(signal.SIGTERM)
        for name in services:
            self.stop(name)
        for name in list(self.procs):
            self.stop(name)

    def logs(self) -> str:
        parts = []
        for log in sorted((self.tmp / "logs").glob("*.log")):
            parts.append(f"----- {log.name}\n{log.read_text(errors='replace')[-3000:]}")
        return "\n".join(parts)


def _listening(port: int) -> bool:
    import socket

    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


CORE = ("store", "ingest", "calibration", "ipm", "fusion")
#: start order: consumers first, the source last (as compose's restarts make any order work)
ORDER = ("store", "calibration", "ipm", "fusion", "nmea", "viewer", "ingest")


def simulate_recording(out: Path, frames: int = 60, preset: str = "set1") -> Path:
    """A recording made with the project's own `anytimefusion simulate`."""
    subprocess.run(
        [sys.executable, "-m", "anytimefusion", "simulate", "--preset", preset, "--out", str(out),
         "--frames", str(frames)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    return out
