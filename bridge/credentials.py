"""Node credentials: a private certificate authority and one TLS identity per role.

Every bridge session is mutual TLS by default: each node presents a certificate signed by the
folder's CA and accepts only peers that do the same, so a process without a key from this
folder can neither connect nor listen in. The certificate's common name is the node's *role*,
which the access-control policy (:mod:`bridge.access`) maps to what it may publish.

Folder layout (``<data>/tls`` by default, created on first use, mode 0700; every file 0600)::

    ca.pem            CA certificate (public; every node needs it)
    ca-key.pem        CA private key (only where certificates are issued)
    <role>-cert.pem   a role's certificate, CN = the role's common name
    <role>-key.pem    its private key (PKCS#8)

Keys are ECDSA P-256 (rustls' default curve). A folder that holds ``ca.pem`` but not the CA
key (a device provisioned from another machine) is never written to: a missing identity there
is an error that says what to copy.
"""

from __future__ import annotations

import datetime as dt
import fcntl
import ipaddress
import os
import stat
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from core.errors import ConfigError

ROLES = ("device", "planner", "operator")
"""The node roles: the device node, the planner node, the operator's console/tools."""
ROUTER = "router"
"""The role of a zenohd router between the nodes (a forwarder, not a node)."""
CA_NAME = "exo-ddpc local CA"
"""Common name of a generated CA."""
LOOPBACK_SANS = ("localhost", "127.0.0.1", "::1")
"""Subject alternative names of every generated certificate (loopback endpoints verify)."""
VALID_DAYS = 3650
"""Validity of generated certificates [days]."""


def common_name(role: str) -> str:
    """The certificate common name of ``role`` (what the access policy matches)."""
    if role not in (*ROLES, ROUTER):
        raise ConfigError(f"unknown role {role!r}; use one of {', '.join((*ROLES, ROUTER))}")
    return f"{role}.exo-ddpc"


@dataclass(frozen=True)
class Identity:
    """The files one node presents and trusts."""

    role: str
    """device, planner or operator."""
    ca: Path
    """CA certificate that signs every trusted peer [path]."""
    cert: Path
    """This node's certificate [path]."""
    key: Path
    """This node's private key [path]."""

    @property
    def common_name(self) -> str:
        """The CN in :attr:`cert`."""
        return common_name(self.role)


def _check_private(path: Path, secret: bool = True) -> None:
    """Refuses a key others may read or write, or a certificate others may replace."""
    st = path.stat()
    open_bits = (stat.S_IRWXG | stat.S_IRWXO) if secret else (stat.S_IWGRP | stat.S_IWOTH)
    if st.st_mode & open_bits:
        what = "readable or writable" if secret else "writable"
        raise ConfigError(
            f"{path} is {what} by other users (mode {stat.S_IMODE(st.st_mode):o}); "
            f"run: chmod 600 {path}",
            path=str(path),
        )
    if st.st_uid != os.getuid():
        raise ConfigError(f"{path} belongs to another user (uid {st.st_uid})", path=str(path))


def _ensure_folder(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    mode = stat.S_IMODE(folder.stat().st_mode)
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        os.chmod(folder, 0o700)


def _write_private(path: Path, data: bytes) -> None:
    from sim.atomic import write_atomic

    write_atomic(path, lambda f: f.write(data), mode=0o600)


def _key_pem(key) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )


def _sans(hosts: Iterable[str]):
    from cryptography import x509

    out, seen = [], set()
    for host in (*LOOPBACK_SANS, *hosts):
        if host in seen:
            continue
        seen.add(host)
        try:
            out.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            out.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(out)


def _new_cert(subject: str, key, issuer_name, issuer_key, ca: bool, hosts: Iterable[str] = ()):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = dt.datetime.now(dt.UTC)
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, subject)])
    b = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(issuer_name or name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=VALID_DAYS))
        .add_extension(x509.BasicConstraints(ca=ca, path_length=0 if ca else None), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
    )
    usage = dict.fromkeys(
        ("content_commitment", "key_encipherment", "data_encipherment", "key_agreement",
         "encipher_only", "decipher_only"), False)  # fmt: skip
    if ca:
        b = b.add_extension(
            x509.KeyUsage(digital_signature=False, key_cert_sign=True, crl_sign=True, **usage),
            critical=True,
        )
    else:
        b = b.add_extension(
            x509.KeyUsage(digital_signature=True, key_cert_sign=False, crl_sign=False, **usage),
            critical=True,
        )
        eku = [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
        b = b.add_extension(x509.ExtendedKeyUsage(eku), critical=False)
        b = b.add_extension(_sans(hosts), critical=False)
    return b.sign(issuer_key or key, hashes.SHA256())


class CertificateFolder:
    """A folder of credentials (see the module docstring).

    Args:
        folder: Where the files live.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)

    @property
    def ca(self) -> Path:
        """The CA certificate."""
        return self.folder / "ca.pem"

    @property
    def ca_key(self) -> Path:
        """The CA private key (absent on provisioned nodes)."""
        return self.folder / "ca-key.pem"

    def cert(self, role: str) -> Path:
        """``<role>-cert.pem``."""
        common_name(role)
        return self.folder / f"{role}-cert.pem"

    def key(self, role: str) -> Path:
        """``<role>-key.pem``."""
        common_name(role)
        return self.folder / f"{role}-key.pem"

    def identity(self, role: str, create: bool = True) -> Identity:
        """The identity of ``role``, generated on first use when this folder may issue.

        Args:
            role: device, planner or operator.
            create: Generate a missing CA (empty folder) or a missing identity (CA key here).

        Raises:
            ConfigError: A file is missing and cannot be made here, or a private file is
                readable by others.
        """
        ident = Identity(role, self.ca, self.cert(role), self.key(role))
        if not all(p.is_file() for p in (ident.ca, ident.cert, ident.key)):
            if not create:
                raise ConfigError(self._missing(role), folder=str(self.folder))
            with self._locked():
                if not self.ca.is_file():
                    self._new_ca()
                if not (ident.cert.is_file() and ident.key.is_file()):
                    if not self.ca_key.is_file():
                        raise ConfigError(self._missing(role), folder=str(self.folder))
                    self.issue(role)
        _check_private(self.folder, secret=False)
        _check_private(ident.key)
        _check_private(ident.cert, secret=False)
        _check_private(ident.ca, secret=False)
        return ident

    def _missing(self, role: str) -> str:
        return (
            f"no {role} credentials in {self.folder} (need ca.pem, {role}-cert.pem, "
            f"{role}-key.pem); issue them where the CA key is (`ddpc keys issue {role}`) and "
            "copy them here (docs/provisioning.md)"
        )

    def _locked(self):
        _ensure_folder(self.folder)
        return _FileLock(self.folder / ".lock")

    def _new_ca(self) -> None:
        from cryptography.hazmat.primitives.asymmetric import ec
        from cryptography.hazmat.primitives.serialization import Encoding

        key = ec.generate_private_key(ec.SECP256R1())
        cert = _new_cert(CA_NAME, key, None, None, ca=True)
        _write_private(self.ca_key, _key_pem(key))
        _write_private(self.ca, cert.public_bytes(Encoding.PEM))

    def issue(self, role: str, hosts: Iterable[str] = (), out: Path | None = None) -> Identity:
        """Issues (or re-issues) the certificate of ``role`` with the CA key here.

        Args:
            role: device, planner or operator.
            hosts: Extra names/addresses the certificate answers for (a device's LAN host
                name or IP, checked by connecting peers), beside loopback.
            out: Write the three files of the identity to this folder instead (provisioning).
        """
        from cryptography import x509
        from cryptography.hazmat.primitives.asymmetric import ec
        from cryptography.hazmat.primitives.serialization import Encoding, load_pem_private_key

        for p in (self.ca, self.ca_key):
            if not p.is_file():
                raise ConfigError(f"{p} missing: this folder cannot issue certificates")
        _check_private(self.ca_key)
        ca_cert = x509.load_pem_x509_certificate(self.ca.read_bytes())
        ca_key = load_pem_private_key(self.ca_key.read_bytes(), password=None)
        key = ec.generate_private_key(ec.SECP256R1())
        cert = _new_cert(common_name(role), key, ca_cert.subject, ca_key, ca=False, hosts=hosts)
        dest = CertificateFolder(out) if out is not None else self
        _ensure_folder(dest.folder)
        _write_private(dest.key(role), _key_pem(key))
        _write_private(dest.cert(role), cert.public_bytes(Encoding.PEM))
        if dest is not self:
            _write_private(dest.ca, self.ca.read_bytes())
        return Identity(role, dest.ca, dest.cert(role), dest.key(role))


class _FileLock:
    """An exclusive ``flock`` on a file: two nodes started at once generate one CA."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd = -1

    def __enter__(self) -> _FileLock:
        self._fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o600)
        fcntl.flock(self._fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc: object) -> None:
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)


DATA_ENV = "EXO_DDPC_DATA"
"""Environment variable naming the data folder (the same as :data:`store.folder.ENV_VAR`)."""


def default_tls_dir() -> Path:
    """``$EXO_DDPC_DATA/tls``, else ``./data/tls``: where nodes find their credentials."""
    return Path(os.environ.get(DATA_ENV) or "data") / "tls"
