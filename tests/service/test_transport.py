"""Session configuration: the network rule (loopback, no scouting) and the real-time queue."""

import json
from pathlib import Path

import pytest

from motioncue.errors import ConfigError
from motioncue.service.transport import DEFAULT_ENDPOINT, RT_QUEUE_BATCHES, session_config

DEPLOY = Path(__file__).resolve().parents[2] / "deploy" / "zenoh"


def _get(conf, path):
    return json.loads(conf.get_json(path))


@pytest.mark.parametrize("mode", ["client", "peer", "router"])
def test_default_sessions_are_loopback_without_scouting(mode):
    conf = session_config(mode)
    assert _get(conf, "scouting/multicast/enabled") is False
    assert _get(conf, "scouting/gossip/enabled") is False
    eps = _get(conf, "listen/endpoints" if mode == "router" else "connect/endpoints")
    assert eps == [DEFAULT_ENDPOINT] and DEFAULT_ENDPOINT.startswith("tcp/127.0.0.1:")
    assert _get(conf, "transport/link/tx/queue/size/real_time") == RT_QUEUE_BATCHES == 16


@pytest.mark.parametrize("name", sorted(p.name for p in DEPLOY.glob("*.json5")))
def test_shipped_zenoh_configs_keep_scouting_off_and_the_real_time_queue(name):
    conf = session_config(None, config_file=DEPLOY / name)
    assert _get(conf, "scouting/multicast/enabled") is False
    assert _get(conf, "scouting/gossip/enabled") is False
    assert _get(conf, "transport/link/tx/queue/size/real_time") == RT_QUEUE_BATCHES


def test_a_config_file_cannot_turn_multicast_scouting_on(tmp_path):
    p = tmp_path / "z.json5"
    p.write_text('{ mode: "client", scouting: { multicast: { enabled: true }, gossip: { enabled: true } } }')
    conf = session_config(None, config_file=p)
    assert _get(conf, "scouting/multicast/enabled") is False and _get(conf, "scouting/gossip/enabled") is False


def test_a_broken_zenoh_config_is_refused_with_its_name(tmp_path):
    p = tmp_path / "broken.json5"
    p.write_text("{ mode: ")
    with pytest.raises(ConfigError, match=r"cannot read zenoh config .*broken\.json5"):
        session_config(None, config_file=p)
