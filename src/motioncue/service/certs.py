"""A private certificate authority for the motion network (``motioncue certs``).

Generates one CA and, per host, a certificate and key for zenoh's TLS transport with
mutual authentication (deploy/zenoh/*-secure.json5): ``ca.pem``, ``HOST.pem``, ``HOST.key``.

- Keys are ECDSA P-256 in PKCS#8 PEM, unencrypted (a router reads them unattended),
  written with mode 0600; certificates are 0644.
- Certificates are X.509 v3 (rustls, zenoh's TLS stack, refuses v1 client certificates):
  the CA has ``CA:TRUE, pathlen:0`` and may only sign; a host certificate has
  ``CA:FALSE``, key usage digitalSignature, extended key usage serverAuth *and*
  clientAuth (the same file serves a router's listener and its outgoing connection), and
  subject alternative names for the host name and its addresses (zenoh verifies the name
  it connected to, e.g. ``192.0.2.20``, against them).
- The CA's private key is never written: it exists only while the command runs. Adding a
  host later means running the command again for every host (a new CA) or using your own
  PKI (deploy/README.md).
- Output is atomic: the files are generated in a private staging folder next to the
  output folder and moved in only when all of them exist; existing files are never
  overwritten unless ``overwrite=True``.
"""

from __future__ import annotations

import datetime as _dt
import ipaddress
import os
import re
import secrets
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from motioncue.errors import ConfigError

DEFAULT_HOSTS = ("sim-host", "motion-host")
#: Addresses put in the certificates' subject alternative names when none are given: the
#: documentation addresses of the shipped two-host configs (deploy/zenoh/*.json5).
DEFAULT_ADDRESSES = {"sim-host": ("192.0.2.10",), "motion-host": ("192.0.2.20",)}
MAX_DAYS = 36500
_HOST_RE = re.compile(r"^[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?(?:\.[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$")


@dataclass(frozen=True)
class IssuedFiles:
    """Where :func:`generate` put the files.

    Attributes
    ----------
    ca_pem : Path
        The CA certificate (``root_ca_certificate`` in the zenoh configs).
    hosts : dict[str, tuple[Path, Path]]
        Per host name: (certificate, private key).
    """

    ca_pem: Path
    hosts: dict


def _check_hosts(hosts, addresses) -> dict[str, list]:
    hosts = list(hosts)
    if not hosts:
        raise ConfigError("certs: give at least one host name (--hosts)")
    seen = set()
    for h in hosts:
        if not isinstance(h, str) or not _HOST_RE.match(h) or len(h) > 253:
            raise ConfigError(f"certs: host name {h!r} is not a DNS name (letters, digits, '-' and '.')")
        if h.lower() == "ca":
            raise ConfigError("certs: host name 'ca' would collide with ca.pem")
        if h.lower() in seen:
            raise ConfigError(f"certs: host {h!r} given twice")
        seen.add(h.lower())
    out = {}
    given = dict(addresses or {})
    unknown = [h for h in given if h not in hosts]
    if unknown:
        raise ConfigError(f"certs: addresses given for {unknown}, which are not among the hosts {hosts}")
    for h in hosts:
        ips = []
        for a in given.get(h, DEFAULT_ADDRESSES.get(h, ())):
            try:
                ips.append(ipaddress.ip_address(a))
            except ValueError:
                raise ConfigError(f"certs: address {a!r} of host {h!r} is not an IP address") from None
        out[h] = ips
    return out


def _name(cn: str):
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "motioncue"),
                      x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _key():
    from cryptography.hazmat.primitives.asymmetric import ec

    return ec.generate_private_key(ec.SECP256R1())


def _key_pem(key) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _cert_pem(cert) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return cert.public_bytes(serialization.Encoding.PEM)


def build(hosts=DEFAULT_HOSTS, days: int = 365, addresses: dict | None = None,
          now: _dt.datetime | None = None) -> dict[str, bytes]:
    """The PEM files of a new CA and one certificate per host, in memory.

    Parameters
    ----------
    hosts : sequence of str
        Host names (DNS names); each gets ``HOST.pem`` and ``HOST.key``.
    days : int
        Validity of every certificate from now, in days (1 .. 36500).
    addresses : dict of str to sequence of str, optional
        IP addresses per host for the subject alternative names. Hosts not listed get
        :data:`DEFAULT_ADDRESSES` (``sim-host`` 192.0.2.10, ``motion-host`` 192.0.2.20) or none.
    now : datetime, optional
        Start of validity (UTC; default: now). Certificates are valid from 5 minutes
        before it, to absorb clock differences between the hosts.

    Returns
    -------
    dict of str to bytes
        File name -> contents: ``ca.pem`` and ``HOST.pem`` / ``HOST.key`` per host.

    Raises
    ------
    ConfigError
        A bad host name, address, or number of days.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import ExtendedKeyUsageOID

    if isinstance(days, bool) or not isinstance(days, int) or not 1 <= days <= MAX_DAYS:
        raise ConfigError(f"certs: --days must be an integer in 1..{MAX_DAYS}, got {days!r}")
    sans = _check_hosts(hosts, addresses)
    now = now or _dt.datetime.now(_dt.timezone.utc)
    start, end = now - _dt.timedelta(minutes=5), now + _dt.timedelta(days=days)

    ca_key = _key()
    ca_name = _name(f"motioncue CA {secrets.token_hex(4)}")     # distinct CAs have distinct names
    ca_ski = x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key())
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(start).not_valid_after(end)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                       data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                       crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
          .add_extension(ca_ski, critical=False)
          .sign(ca_key, hashes.SHA256()))
    files = {"ca.pem": _cert_pem(ca)}
    aki = x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(ca_ski)
    for host, ips in sans.items():
        key = _key()
        alt = [x509.DNSName(host), *(x509.IPAddress(ip) for ip in ips)]
        cert = (x509.CertificateBuilder().subject_name(_name(host)).issuer_name(ca_name).public_key(key.public_key())
                .serial_number(x509.random_serial_number()).not_valid_before(start).not_valid_after(end)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                             data_encipherment=False, key_agreement=False, key_cert_sign=False,
                                             crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
                .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                      ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
                .add_extension(x509.SubjectAlternativeName(alt), critical=False)
                .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
                .add_extension(aki, critical=False)
                .sign(ca_key, hashes.SHA256()))
        files[f"{host}.pem"] = _cert_pem(cert)
        files[f"{host}.key"] = _key_pem(key)
    return files


def generate(out_dir: str | Path, hosts=DEFAULT_HOSTS, days: int = 365, addresses: dict | None = None,
             overwrite: bool = False) -> IssuedFiles:
    """Write a new CA and per-host certificates and keys into ``out_dir``, atomically.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created if missing, mode 0755); e.g. ``/etc/motioncue/tls``.
    hosts, days, addresses
        As in :func:`build`.
    overwrite : bool
        Replace existing files of the same names (default: refuse).

    Returns
    -------
    IssuedFiles
        The paths written.

    Raises
    ------
    ConfigError
        Bad arguments, an existing file (without ``overwrite``), or an output folder that
        cannot be written. Nothing is left in ``out_dir`` in that case.
    """
    files = build(hosts, days, addresses)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"certs: --out {out} exists and is not a folder")
    clash = sorted(n for n in files if (out / n).exists())
    if clash and not overwrite:
        raise ConfigError(f"certs: {out} already holds {', '.join(clash)} (refusing to overwrite; --force replaces them)")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.certs."))   # mode 0700
    except OSError as exc:
        raise ConfigError(f"certs: cannot write next to {out}: {exc}") from None
    try:
        for name, data in files.items():
            p = stage / name
            fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600 if name.endswith(".key") else 0o644)
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.chmod(p, 0o600 if name.endswith(".key") else 0o644)      # whatever the umask
        if not out.exists():
            os.chmod(stage, 0o755)
            os.rename(stage, out)           # the whole set appears at once
        else:
            # the folder exists: the keys first, the CA last, so a reader that sees ca.pem sees everything
            for name in sorted(files, key=lambda n: (n == "ca.pem", n)):
                os.replace(stage / name, out / name)
    except OSError as exc:
        raise ConfigError(f"certs: cannot write {out}: {exc}") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    hosts_out = {h: (out / f"{h}.pem", out / f"{h}.key") for h in _check_hosts(hosts, addresses)}
    return IssuedFiles(out / "ca.pem", hosts_out)
