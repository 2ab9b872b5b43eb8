"""``mecanav certs``: a CA and per-machine certificates that TLS accepts."""

from __future__ import annotations

import stat

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from mecanav.cli import main
from mecanav.tools.certs import CertsError, make_certs


def load(path):
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_each_machine_gets_a_ca_signed_certificate_named_for_it(tmp_path):
    make_certs(tmp_path, ["pi", "laptop"], hosts=["192.168.1.20", "robot.lan"])
    ca = load(tmp_path / "ca.pem")
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for machine in ("pi", "laptop"):
        cert = load(tmp_path / f"{machine}.pem")
        cert.verify_directly_issued_by(ca)  # raises if not signed by the CA
        common = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
        assert [a.value for a in common] == [machine]
        names = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName)
        assert set(names.value.get_values_for_type(x509.DNSName)) == {
            machine,
            "localhost",
            "robot.lan",
        }
        ips = {str(ip) for ip in names.value.get_values_for_type(x509.IPAddress)}
        assert ips == {"127.0.0.1", "192.168.1.20"}
        assert isinstance(cert.public_key(), ec.EllipticCurvePublicKey)


def test_private_keys_are_readable_by_their_owner_only(tmp_path):
    make_certs(tmp_path, ["pi"])
    for key in ("ca.key", "pi.key"):
        mode = stat.S_IMODE((tmp_path / key).stat().st_mode)
        assert mode == 0o600, (key, oct(mode))


def test_a_machine_added_later_is_signed_by_the_same_ca(tmp_path):
    make_certs(tmp_path, ["pi"])
    ca_before = (tmp_path / "ca.pem").read_bytes()
    make_certs(tmp_path, ["laptop"])
    assert (tmp_path / "ca.pem").read_bytes() == ca_before
    load(tmp_path / "laptop.pem").verify_directly_issued_by(load(tmp_path / "ca.pem"))
    load(tmp_path / "pi.pem").verify_directly_issued_by(load(tmp_path / "ca.pem"))


@pytest.mark.parametrize("name", ["", "a/b", "ca", "-x", "pi laptop"])
def test_a_name_that_is_no_file_or_common_name_is_refused(tmp_path, name):
    with pytest.raises(CertsError, match="machine name"):
        make_certs(tmp_path, [name])


def test_the_cli_writes_the_files_and_lists_them(tmp_path, capsys):
    assert main(["certs", str(tmp_path / "c"), "--machines", "pi", "laptop"]) == 0
    listed = capsys.readouterr().out.split()
    assert sorted(p.rsplit("/", 1)[1] for p in listed) == sorted(
        ["ca.pem", "ca.key", "pi.pem", "pi.key", "laptop.pem", "laptop.key"]
    )
    assert main(["certs", str(tmp_path / "c"), "--machines", "a/b"]) == 2
