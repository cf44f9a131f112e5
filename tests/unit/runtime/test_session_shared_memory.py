"""Zenoh shared memory is off in every session ``zenoh_config`` builds (resident memory:
each receiver would map the sender's 16 MB pool whole)."""

import json

import pytest
from anytimefusion.runtime.session import zenoh_config


@pytest.mark.parametrize("mode", ["client", "router"])
def test_shared_memory_is_off(mode, tmp_path):
    assert json.loads(zenoh_config(mode=mode).get_json("transport/shared_memory/enabled")) is False
    cfg_file = tmp_path / "z.json5"
    cfg_file.write_text("{ transport: { shared_memory: { enabled: true } } }")
    cfg = zenoh_config(mode=mode, config_file=cfg_file)
    assert json.loads(cfg.get_json("transport/shared_memory/enabled")) is False
