"""The shipped zenoh configs, read by zenoh itself: scouting off, loopback for local stages, TLS paths."""

import json
import re
from pathlib import Path

import pytest

zenoh = pytest.importorskip("zenoh")

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted((ROOT / "deploy" / "zenoh").glob("*.json5")) + sorted((ROOT / "config" / "zenoh").glob("*.json5"))
NETWORK = {"tcp/192.0.2.20:7447", "tls/192.0.2.20:7447"}          # the documented motion-network listener


def _get(conf, key):
    return json.loads(conf.get_json(key))


def _endpoints(v, mode="router"):
    """A list, or zenoh's per-mode form ({router: [...], peer: [...]}): the entry of ``mode``."""
    return v if isinstance(v, list) else list(v.get(mode, []))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_every_shipped_config_loads_with_scouting_off_and_listens_on_loopback_or_the_motion_network(path):
    conf = zenoh.Config.from_file(str(path))
    assert _get(conf, "scouting/multicast/enabled") is False
    assert _get(conf, "scouting/gossip/enabled") is False
    for ep in _endpoints(_get(conf, "listen/endpoints"), _get(conf, "mode")):
        assert ep.startswith(("tcp/127.0.0.1:", "tcp/[::1]:")) or ep in NETWORK, f"{path.name} listens on {ep}"


def test_the_secure_pair_is_mutual_tls_on_the_network_and_plain_tcp_only_on_loopback():
    d = ROOT / "deploy" / "zenoh"
    motion = zenoh.Config.from_file(str(d / "motion-host-secure.json5"))
    sim = zenoh.Config.from_file(str(d / "sim-host-secure.json5"))
    assert _endpoints(_get(motion, "listen/endpoints")) == ["tcp/127.0.0.1:7447", "tls/192.0.2.20:7447"]
    assert _endpoints(_get(sim, "listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert _endpoints(_get(sim, "connect/endpoints")) == ["tls/192.0.2.20:7447"]
    t = _get(motion, "transport/link/tls")
    assert t["enable_mtls"] is True and t["verify_name_on_connect"] is True
    assert (t["root_ca_certificate"], t["listen_certificate"], t["listen_private_key"]) == (
        "/etc/motioncue/tls/ca.pem", "/etc/motioncue/tls/motion-host.pem", "/etc/motioncue/tls/motion-host.key")
    t = _get(sim, "transport/link/tls")
    assert t["enable_mtls"] is True and t["verify_name_on_connect"] is True     # sends its certificate
    assert (t["root_ca_certificate"], t["connect_certificate"], t["connect_private_key"]) == (
        "/etc/motioncue/tls/ca.pem", "/etc/motioncue/tls/sim-host.pem", "/etc/motioncue/tls/sim-host.key")
    a = _get(sim, "transport/auth/usrpwd")
    assert a["user"] == "sim-host" and a["dictionary_file"] == "/etc/motioncue/credentials.txt"
    assert _get(motion, "access_control")["enabled"] is True


@pytest.mark.parametrize("name", ["sim-host-secure.json5", "motion-host-secure.json5", "router-secure.json5"])
def test_rewriting_the_etc_prefix_moves_every_file_the_config_reads(name, tmp_path):
    """deploy/README.md: install elsewhere by replacing /etc/motioncue (what tests/service/test_two_host.py does)."""
    text = (ROOT / "deploy" / "zenoh" / name).read_text()
    body = "\n".join(l.split("//")[0] if not l.strip().startswith("//") else "" for l in text.splitlines())
    paths = re.findall(r'"(/[^"]+)"', body)
    assert paths and all(p.startswith("/etc/motioncue/") for p in paths), paths
    moved = tmp_path / name
    moved.write_text(text.replace("/etc/motioncue", "/srv/mc"))
    conf = zenoh.Config.from_file(str(moved))
    tls = json.loads(conf.get_json("transport/link/tls"))
    auth = json.loads(conf.get_json("transport/auth/usrpwd"))
    files = [v for v in (*tls.values(), auth["dictionary_file"]) if isinstance(v, str) and v.startswith("/")]
    assert files and all(f.startswith("/srv/mc/") for f in files)
