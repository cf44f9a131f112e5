"""``anytimefusion up``: the embedded default — a Zenoh router in this process, the store on
SQLite under ``--data-dir``, every service as a child process (restarted when it crashes),
live progress and a rolling summary of fused tracks; ``--until-done`` exits when the recording
ends and prints the accuracy summary. With ``--speed max`` the replay runs in lockstep
(``AF_LOCKSTEP``): every stage handles every frame in order, as ``evaluate`` does.

``--secure`` runs the router with mutual TLS, passwords and the deny-by-default access-control
list, each child under its own identity (:mod:`~anytimefusion.commands.up.secure`). Every
child exits when ``up`` does, even after ``kill -9`` (:mod:`~anytimefusion.commands.up.child`),
and ``up`` refuses to start while a router at its endpoint has live services of the same
vessel root (:mod:`~anytimefusion.commands.up.guard`)."""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import sys
import threading
import time
from pathlib import Path

from anytimefusion.commands.up import commissioning, console, guard, secure
from anytimefusion.commands.up.console import Monitor, connect_of
from anytimefusion.commands.up.supervisor import Supervisor
from anytimefusion.io.messages import keys
from anytimefusion.runtime.session import open_router

__all__ = ["HELP", "NAME", "SERVICES", "Supervisor", "add_arguments", "run"]

NAME = "up"
HELP = "run the whole pipeline locally: embedded router, store, every service, live tracks"

SERVICES = ("store", "calibration", "ipm", "fusion")
#: the lockstep stages of a ``--speed max`` replay, in pipeline order
LOCKSTEP = "calibration,ipm,fusion"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group()
    src.add_argument("--preset", help="simulated preset (set1, set2, set3, autocal)")
    src.add_argument("--recording", type=Path, help="recording directory to replay")
    parser.add_argument(
        "--listen",
        default=None,
        help="router endpoint (default tcp/127.0.0.1:7447; tls/127.0.0.1:7447 with --secure)",
    )
    parser.add_argument(
        "--secure",
        action="store_true",
        help="mutual TLS, passwords and the deny-by-default ACL; certificates made (or reused) "
        "under DATA_DIR/secrets, one identity per service",
    )
    parser.add_argument(
        "--router-config",
        type=Path,
        default=None,
        help="json5 config of the router (with --secure: instead of the shipped secure one, "
        f"its {secure.SECRETS_MOUNT} paths pointed at DATA_DIR/secrets)",
    )
    parser.add_argument("--data-dir", type=Path, default=Path("data"), help="store, logs, cache")
    parser.add_argument("--vessel", default=keys.DEFAULT_VESSEL)
    parser.add_argument(
        "--speed",
        default=None,
        help="replay speed factor or 'max' (default: 1, max with --until-done)",
    )
    parser.add_argument("--until-done", action="store_true", help="exit at the end, print accuracy")
    parser.add_argument(
        "--keep-store",
        action="store_true",
        help="with --until-done, keep the store's calibration from earlier runs",
    )
    parser.add_argument("--max-frames", type=int, help="stop the source after N frames")
    parser.add_argument("--quiet", action="store_true", help="no live display")
    parser.add_argument(
        "--commission",
        default=None,
        help="calibration run replayed first when the store has no converged azimuth model for "
        "every camera: a preset, a recording directory or 'none' (default: autocal with "
        "--preset, none with --recording)",
    )
    parser.add_argument(
        "--offline",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="with --until-done, also run the offline pipeline (the stored models frozen, as "
        "evaluate) on the same recording and print its figure beside the bus's",
    )
    parser.add_argument(
        "--viewer-port",
        type=int,
        default=int(os.environ.get("AF_VIEWER_PORT", "8090")),
        help="port of the live web viewer (AF_VIEWER_PORT, default %(default)s; -1: no viewer)",
    )


def _source_of(
    preset: str | None, recording: Path | None, max_frames: int | None, data_dir: Path
) -> tuple[list[str], Path | None, int]:
    """A recording directory or else a preset (replayed from the cache under ``data_dir``,
    simulated live into it the first time): ingest's arguments, the recording and its
    length."""
    from anytimefusion.io.recording import open_recording

    if recording is not None:
        rec = open_recording(recording)
        return ["--recording", str(recording)], recording, len(rec)
    assert preset is not None
    name = preset if not max_frames else f"{preset}-first{max_frames}"
    cache = data_dir / "recordings" / name
    try:
        rec = open_recording(cache)
        return ["--recording", str(cache)], cache, len(rec)
    except Exception:
        shutil.rmtree(cache, ignore_errors=True)
        shutil.rmtree(cache.with_name(cache.name + ".partial"), ignore_errors=True)
    from anytimefusion import sim

    total = sim.load_preset(preset).frames
    cache.parent.mkdir(parents=True, exist_ok=True)
    print(f"[up] simulating {preset} live (recorded to {cache} for next time)", file=sys.stderr)
    return ["--preset", preset, "--record-to", str(cache)], cache, total


def _start_viewer(sup: Supervisor, port: int) -> str | None:
    """Start the web viewer (``services.viewer``) on ``port``; its URL, or ``None`` when it is
    off (``port < 0``) or the port is taken (a warning, the pipeline runs without it)."""
    if port < 0:
        return None
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind(("127.0.0.1", port))  # 0: pick a free one
            port = probe.getsockname()[1]
        except OSError:
            print(
                f"[up] viewer: port {port} is taken; no viewer (--viewer-port to change)",
                file=sys.stderr,
            )
            return None
    sup.add("viewer", [], {"AF_INSTANCE": "viewer-up", "AF_VIEWER_PORT": str(port)})
    return f"http://127.0.0.1:{port}/"


def _router_config(args: argparse.Namespace, data_dir: Path) -> tuple[Path | None, Path | None]:
    """The router's config file and, with ``--secure``, the secrets directory (its
    certificates made or reused first)."""
    if not args.secure:
        return args.router_config, None
    secrets = data_dir / "secrets"
    made = secure.ensure_secrets(secrets)
    print(
        f"[up] secure: {'made' if made else 'reusing'} test certificates in {secrets}",
        file=sys.stderr,
    )
    return secure.router_config(secrets, args.router_config), secrets


def run(args: argparse.Namespace) -> int:
    data_dir: Path = args.data_dir.resolve()
    log_dir = data_dir / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    listen = args.listen or ("tls/127.0.0.1:7447" if args.secure else "tcp/127.0.0.1:7447")
    root = keys.root(args.vessel)
    connect = connect_of(listen)
    router_config, secrets = _router_config(args, data_dir)
    probe = secure.client_config(secrets, "viewer") if secrets is not None else None
    guard.refuse_if_running(connect, root, probe)  # before touching the store of a running one
    speed = args.speed or ("max" if args.until_done else "1")
    db = data_dir / "store.sqlite"
    commission = commissioning.commission_source(args)
    if args.until_done and not args.keep_store and commission is None:
        # learning online from an empty store (the models of earlier runs would bias it)
        for suffix in ("", "-wal", "-shm"):
            Path(f"{db}{suffix}").unlink(missing_ok=True)
    source_args, recording, total = _source_of(
        args.preset or "set1", args.recording, args.max_frames, data_dir
    )
    if args.max_frames:
        total = min(total, args.max_frames)
        source_args += ["--max-frames", str(args.max_frames)]
    router = open_router(listen, config_file=router_config)
    env = {
        **os.environ,
        "AF_CONNECT": connect,
        "AF_ROOT": root,
        "AF_VESSEL": args.vessel,
        "AF_STORE_DB": str(db),
        "PYTHONUNBUFFERED": "1",
    }
    if speed == "max":  # a lockstep replay: no frame or output may be dropped under load
        env.setdefault("AF_CONGESTION", "block")
        env.setdefault("AF_LOCKSTEP", LOCKSTEP)
    sup = Supervisor(env, log_dir, None if secrets is None else secrets / "clients")
    mon = Monitor(router, root)
    stop = threading.Event()
    previous = {
        sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGTERM, signal.SIGINT)
    }
    started = time.monotonic()
    code = 0
    try:
        sup.add("store", [], {"AF_INSTANCE": "store-up"})
        sup.wait_alive(router, root, ["store"], stop)
        viewer_url = _start_viewer(sup, args.viewer_port)
        print(f"[up] router on {listen}; logs in {log_dir}; Ctrl-C stops", file=sys.stderr)
        if viewer_url:
            print(f"[up] viewer: {viewer_url}", file=sys.stderr)
        if commission is not None:
            cameras = commissioning.camera_names(*commission, data_dir)
            if commissioning.commissioned(router, root, cameras):
                print(
                    "[up] cameras commissioned already (converged models in the store)",
                    file=sys.stderr,
                )
            else:
                c_source = _source_of(commission[0], commission[1], None, data_dir)
                commissioning.commission(
                    sup, router, mon, root, c_source, stop, args.quiet, started, cameras
                )
                if not commissioning.commissioned(router, root, cameras):
                    print(
                        "[up] commissioning did not converge every camera: those learn online",
                        file=sys.stderr,
                    )
        if stop.is_set():
            raise KeyboardInterrupt
        for name in SERVICES[1:]:
            extra = {"AF_INSTANCE": f"{name}-up"}
            sup.add(name, [], extra)
        sup.wait_alive(router, root, SERVICES, stop)
        sup.add("ingest", [*source_args, "--speed", speed], {"AF_INSTANCE": "ingest-up"})
        print(f"[up] watch tracks: anytimefusion tracks --connect {connect}", file=sys.stderr)
        last_print = 0.0
        source_done = False
        while not stop.is_set():
            sup.poll()
            ingest = sup.children["ingest"]
            if ingest.finished is not None and not source_done:
                source_done = True
                # ingest is done (in lockstep, once every stage acknowledged its last frame):
                # the fused objects of the last frames may still be on their way (frames
                # missing after that are reported by the evaluation, not hidden)
                deadline = time.monotonic() + 15.0
                while mon.frames() < total and time.monotonic() < deadline:
                    time.sleep(0.05)
                last = total - 1
                if console.report_lag(mon, total, sys.stdout):
                    for name in ("calibration", "ipm", "fusion"):
                        if mon.counter(name, "last_seq") < last:
                            sup.dump_stacks(name)
                if not args.quiet:
                    print("\n".join(console.summary_lines(mon, total, started, sup.restarts())))
                if args.until_done:
                    break
                print(
                    "[up] the source is done; services keep running (Ctrl-C stops)", file=sys.stderr
                )
            now = time.monotonic()
            if not args.quiet and now - last_print >= 2.0:
                last_print = now
                lines = console.summary_lines(mon, total, started, sup.restarts())
                print("\n".join(lines), flush=True)
            stop.wait(0.1)
        if stop.is_set():
            print("\n[up] stopping", file=sys.stderr)
        elif args.until_done and recording is not None:
            elapsed = time.monotonic() - started
            print(f"[up] done in {elapsed:.1f} s", file=sys.stderr)
            models = commissioning.stored_models(router, root) if commission is not None else None
            if args.offline:
                print("[up] running the offline pipeline on the same recording", file=sys.stderr)
            code = console.evaluate(mon, recording, sys.stdout, models or None, args.offline)
    except KeyboardInterrupt:
        print("\n[up] stopping", file=sys.stderr)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        try:
            sup.stop()
        finally:  # the router's threads would keep the interpreter from exiting
            mon.close()
            router.close()
    return code
