"""Node credentials: generated on first use, owner-only, checked on load, issued for other
machines without the CA key; the certificates are read back with the cryptography parser."""

import ipaddress
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from bridge.credentials import ROLES, CertificateFolder, common_name
from core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def cert(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_first_use_generates_owner_only_files_even_under_an_open_umask(tmp_path):
    old = os.umask(0)  # the worst case: every new file would be world-readable
    try:
        folder = CertificateFolder(tmp_path / "data" / "tls")
        for role in ROLES:
            folder.identity(role)
    finally:
        os.umask(old)
    names = sorted(p.name for p in folder.folder.glob("*.pem"))
    assert names == sorted(["ca.pem", "ca-key.pem"] + [f"{r}-{k}.pem" for r in ROLES
                                                        for k in ("cert", "key")])
    assert mode(folder.folder) == 0o700
    assert {p.name: mode(p) for p in folder.folder.glob("*.pem")} == dict.fromkeys(names, 0o600)


def test_certificates_carry_the_role_and_chain_to_the_ca(tmp_path):
    folder = CertificateFolder(tmp_path)
    ca = cert(folder.identity("device").ca)
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for role in ROLES:
        c = cert(folder.identity(role).cert)
        cn = c.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value
        assert cn == common_name(role) == f"{role}.exo-ddpc"
        c.verify_directly_issued_by(ca)  # raises if the CA did not sign it
        eku = c.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH} <= set(eku)
        san = c.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert ipaddress.ip_address("127.0.0.1") in san.get_values_for_type(x509.IPAddress)
        assert isinstance(c.public_key(), ec.EllipticCurvePublicKey)
        assert not c.extensions.get_extension_for_class(x509.BasicConstraints).value.ca


def test_a_key_readable_by_others_is_refused_with_the_fix(tmp_path):
    folder = CertificateFolder(tmp_path)
    ident = folder.identity("planner")
    os.chmod(ident.key, 0o640)
    with pytest.raises(ConfigError, match=r"readable or writable by other users .*chmod 600"):
        folder.identity("planner")
    os.chmod(ident.key, 0o600)
    os.chmod(ident.ca, 0o666)  # a CA others could swap would let them in
    with pytest.raises(ConfigError, match=r"ca\.pem is writable by other users"):
        folder.identity("planner")


def test_a_provisioned_folder_without_the_ca_key_never_issues(tmp_path):
    lab = CertificateFolder(tmp_path / "lab")
    lab.identity("operator")
    out = tmp_path / "exo1"
    ident = lab.issue("device", hosts=("exo1.lab", "10.0.0.5"), out=out)
    assert sorted(p.name for p in out.iterdir()) == ["ca.pem", "device-cert.pem",
                                                     "device-key.pem"]  # fmt: skip
    assert mode(out) == 0o700 and all(mode(p) == 0o600 for p in out.iterdir())
    san = cert(ident.cert).extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "exo1.lab" in san.get_values_for_type(x509.DNSName)
    assert ipaddress.ip_address("10.0.0.5") in san.get_values_for_type(x509.IPAddress)
    device = CertificateFolder(out)
    assert device.identity("device").cert == out / "device-cert.pem"
    with pytest.raises(ConfigError, match=r"no planner credentials .*`ddpc keys issue planner`"):
        device.identity("planner")
    assert sorted(p.name for p in out.glob("*.pem")) == ["ca.pem", "device-cert.pem",
                                                         "device-key.pem"]  # fmt: skip


def test_two_nodes_starting_at_once_share_one_ca(tmp_path):
    folder = tmp_path / "tls"
    code = ("import sys; from bridge.credentials import CertificateFolder; "
            "CertificateFolder(sys.argv[1]).identity(sys.argv[2])")  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-c", code, str(folder), role], env=env)
             for role in ("device", "planner")]  # fmt: skip
    assert [p.wait(timeout=60) for p in procs] == [0, 0]
    ca = cert(folder / "ca.pem")
    for role in ("device", "planner"):
        cert(folder / f"{role}-cert.pem").verify_directly_issued_by(ca)


def test_the_console_makes_every_identity_in_a_fresh_data_folder(tmp_path):
    from console.nodes import console_session, credentials

    folder = credentials(tmp_path)
    assert folder.folder == tmp_path / "tls"
    assert all((tmp_path / "tls" / f"{r}-key.pem").is_file() for r in ROLES)
    cfg = console_session(tmp_path, (7001, 7002))
    assert cfg.connect == ("tls/127.0.0.1:7001", "tls/127.0.0.1:7002")
    assert cfg.identity.role == "operator"


def test_the_data_folder_variable_matches_the_store():
    from bridge.credentials import DATA_ENV
    from store.folder import ENV_VAR

    assert DATA_ENV == ENV_VAR
