"""`motioncue certs`: a private CA and per-host certificates for zenoh's mutual TLS."""

import ipaddress
import os
import stat
import subprocess
import sys

import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from motioncue.errors import ConfigError
from motioncue.service.certs import MAX_DAYS, build, generate

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)


def _load(path):
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_generate_writes_a_ca_and_one_certificate_and_key_per_host(tmp_path):
    out = tmp_path / "tls"
    issued = generate(out, ["sim-host", "motion-host"], days=30)
    assert sorted(p.name for p in out.iterdir()) == ["ca.pem", "motion-host.key", "motion-host.pem", "sim-host.key",
                                                    "sim-host.pem"]
    assert issued.ca_pem == out / "ca.pem" and issued.hosts["sim-host"] == (out / "sim-host.pem", out / "sim-host.key")
    for name in ("sim-host.key", "motion-host.key"):
        assert stat.S_IMODE(os.stat(out / name).st_mode) == 0o600
    for name in ("ca.pem", "sim-host.pem", "motion-host.pem"):
        assert stat.S_IMODE(os.stat(out / name).st_mode) == 0o644
    ca = _load(out / "ca.pem")
    assert ca.version == x509.Version.v3
    bc = ca.extensions.get_extension_for_class(x509.BasicConstraints)
    assert bc.critical and bc.value.ca and bc.value.path_length == 0
    ku = ca.extensions.get_extension_for_class(x509.KeyUsage).value
    assert ku.key_cert_sign and not ku.digital_signature
    for host, ip in (("sim-host", "192.0.2.10"), ("motion-host", "192.0.2.20")):
        c = _load(out / f"{host}.pem")
        assert c.version == x509.Version.v3                      # rustls refuses v1 client certificates
        c.verify_directly_issued_by(ca)                          # signed by this CA
        assert c.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == host
        san = c.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert san.get_values_for_type(x509.DNSName) == [host]
        assert san.get_values_for_type(x509.IPAddress) == [ipaddress.ip_address(ip)]
        assert not c.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
        eku = c.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert ExtendedKeyUsageOID.SERVER_AUTH in eku and ExtendedKeyUsageOID.CLIENT_AUTH in eku
        days = (c.not_valid_after_utc - c.not_valid_before_utc).total_seconds() / 86400
        assert 30.0 < days < 30.01                               # 30 days from now, valid from 5 min ago
        key = (out / f"{host}.key").read_bytes()
        assert key.startswith(b"-----BEGIN PRIVATE KEY-----")    # PKCS#8, unencrypted
        from cryptography.hazmat.primitives.serialization import load_pem_private_key

        assert load_pem_private_key(key, None).public_key().public_numbers() == c.public_key().public_numbers()


def test_two_runs_give_two_cas_that_do_not_trust_each_other(tmp_path):
    a, b = build(["h"]), build(["h"])
    ca_a = x509.load_pem_x509_certificate(a["ca.pem"])
    ca_b = x509.load_pem_x509_certificate(b["ca.pem"])
    assert ca_a.subject != ca_b.subject
    x509.load_pem_x509_certificate(a["h.pem"]).verify_directly_issued_by(ca_a)
    with pytest.raises(Exception):
        x509.load_pem_x509_certificate(b["h.pem"]).verify_directly_issued_by(ca_a)


def test_addresses_replace_the_defaults_and_other_hosts_get_none():
    f = build(["motion-host", "visual"], addresses={"motion-host": ["10.1.2.3", "fd00::7"]})
    san = x509.load_pem_x509_certificate(f["motion-host.pem"]).extensions.get_extension_for_class(
        x509.SubjectAlternativeName).value
    assert san.get_values_for_type(x509.IPAddress) == [ipaddress.ip_address("10.1.2.3"), ipaddress.ip_address("fd00::7")]
    san = x509.load_pem_x509_certificate(f["visual.pem"]).extensions.get_extension_for_class(
        x509.SubjectAlternativeName).value
    assert san.get_values_for_type(x509.DNSName) == ["visual"] and san.get_values_for_type(x509.IPAddress) == []


@pytest.mark.parametrize("kw, match", [
    (dict(hosts=[]), r"at least one host"),
    (dict(hosts=["sim host"]), r"host name 'sim host' is not a DNS name"),
    (dict(hosts=["-x"]), r"host name '-x' is not a DNS name"),
    (dict(hosts=["ca"]), r"'ca' would collide with ca.pem"),
    (dict(hosts=["a", "A"]), r"host 'A' given twice"),
    (dict(hosts=["a"], days=0), r"--days must be an integer in 1..36500, got 0"),
    (dict(hosts=["a"], days=MAX_DAYS + 1), r"--days must be an integer"),
    (dict(hosts=["a"], days=1.5), r"--days must be an integer"),
    (dict(hosts=["a"], addresses={"a": ["not-an-ip"]}), r"address 'not-an-ip' of host 'a' is not an IP address"),
    (dict(hosts=["a"], addresses={"b": ["10.0.0.1"]}), r"addresses given for \['b'\], which are not among the hosts"),
])
def test_bad_arguments_are_refused_by_name(kw, match):
    with pytest.raises(ConfigError, match=match):
        build(**kw)


def test_existing_files_are_never_overwritten_without_force_and_nothing_is_left_half_written(tmp_path):
    out = tmp_path / "tls"
    generate(out, ["sim-host"])
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(ConfigError, match=r"already holds ca.pem, sim-host.key, sim-host.pem"):
        generate(out, ["sim-host"])
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["tls"]          # no staging folder left behind
    generate(out, ["sim-host"], overwrite=True)
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert after.keys() == before.keys() and after["ca.pem"] != before["ca.pem"]
    assert stat.S_IMODE(os.stat(out / "sim-host.key").st_mode) == 0o600
    f = tmp_path / "a-file"
    f.write_text("x")
    with pytest.raises(ConfigError, match=r"exists and is not a folder"):
        generate(f, ["sim-host"])


def test_certs_command(tmp_path):
    out = tmp_path / "pki"
    r = subprocess.run([sys.executable, "-m", "motioncue.cli", "certs", "--out", str(out), "--hosts",
                        "sim-host, motion-host,visual", "--days", "10", "--address", "visual=198.51.100.7"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["ca.pem"] + [f"{h}.{e}" for h in ("sim-host", "motion-host", "visual") for e in ("pem", "key")])
    assert "motion-host: certificate" in r.stderr
    c = _load(out / "visual.pem")
    assert c.extensions.get_extension_for_class(x509.SubjectAlternativeName).value.get_values_for_type(
        x509.IPAddress) == [ipaddress.ip_address("198.51.100.7")]
    r = subprocess.run([sys.executable, "-m", "motioncue.cli", "certs", "--out", str(out)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "refusing to overwrite" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "motioncue.cli", "certs", "--out", str(out), "--force", "--address",
                        "bad"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--address 'bad': expected HOST=IP" in r.stderr
