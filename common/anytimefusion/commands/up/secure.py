"""``anytimefusion up --secure``: the test certificates, the secure router config and one client
config per child, all under one secrets directory (``<data-dir>/secrets``).

The certificates, ``users.txt`` and ``clients/<identity>.json5`` come from ``make-test-ca.sh``
(shipped in this package; ``deploy/zenoh/tls/make-test-ca.sh`` is the same file) and are
reused while the router's certificate is valid for another day. The router config is the
shipped ``router-secure.json5`` (or ``--router-config``) with its secret paths pointed at that
directory."""

from __future__ import annotations

import os
import shutil
import subprocess
from importlib import resources
from pathlib import Path

from anytimefusion.errors import ConfigError

#: where the shipped configs expect the secrets (a container's mount point)
SECRETS_MOUNT = "/etc/anytimefusion/secrets"
#: the identities make-test-ca.sh issues a certificate, a password and a client config for
IDENTITIES = ("store", "ingest", "calibration", "ipm", "fusion", "nmea", "viewer", "shore")
#: a reused router certificate must stay valid at least this long, s
MIN_VALIDITY_S = 86400

_HERE = resources.files(__package__ or "anytimefusion.commands.up")


def secure_router_template() -> str:
    """The text of the shipped secure router config."""
    return (_HERE / "router-secure.json5").read_text()


def client_config(secrets: Path, identity: str) -> Path:
    """The client config (certificate, user, password) of ``identity``."""
    return secrets / "clients" / f"{identity}.json5"


def _usable(secrets: Path) -> bool:
    needed = [secrets / n for n in ("ca.pem", "router.pem", "router-key.pem", "users.txt")]
    needed += [client_config(secrets, name) for name in IDENTITIES]
    if not all(path.is_file() for path in needed):
        return False
    check = ["openssl", "x509", "-checkend", str(MIN_VALIDITY_S), "-noout"]
    done = subprocess.run([*check, "-in", str(secrets / "router.pem")], capture_output=True)
    return done.returncode == 0


def ensure_secrets(secrets: Path) -> bool:
    """Make the test CA, certificates and client configs in ``secrets`` unless usable ones are
    there; whether they were made now. ``ConfigError`` without ``openssl``."""
    if shutil.which("openssl") is None:
        raise ConfigError("up --secure needs the openssl command to make its test certificates")
    if _usable(secrets):
        return False
    shutil.rmtree(secrets, ignore_errors=True)
    env = dict(os.environ, MOUNT_DIR=str(secrets), ROUTER_HOST="localhost")
    with resources.as_file(_HERE / "make-test-ca.sh") as script:
        done = subprocess.run(
            ["sh", str(script), str(secrets)], env=env, capture_output=True, text=True, timeout=120
        )
    if done.returncode != 0:
        raise ConfigError(f"make-test-ca.sh failed: {done.stderr.strip()[-500:]}")
    return True


def router_config(secrets: Path, template: Path | None = None) -> Path:
    """The secure router config (``template`` or the shipped one) with its secret paths in
    ``secrets``, written there; its path."""
    text = template.read_text() if template is not None else secure_router_template()
    out = secrets / "router.json5"
    out.write_text(text.replace(SECRETS_MOUNT, str(secrets)))
    return out
