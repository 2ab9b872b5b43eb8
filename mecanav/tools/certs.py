"""``mecanav certs``: a small certificate authority and one certificate per machine.

Zenoh's mutual TLS wants, on every machine, the CA's certificate (to check the
other side) and the machine's own certificate and key (to show it). The
machine's name is the certificate's common name, which is what the access
control rules in ``[zenoh.access]`` name. Files written to ``DIR``::

    ca.pem  ca.key            the authority (keep ca.key off the robot)
    <machine>.pem <machine>.key   one pair per machine, signed by the CA

An existing CA in ``DIR`` is reused, so adding a machine later keeps the
others' certificates valid. Keys are ECDSA P-256, written owner-only.

Errors::

    CertsError   a bad machine name, or a CA in DIR that cannot be read
"""

from __future__ import annotations

import datetime
import ipaddress
import logging
import os
import re
import sys
from pathlib import Path

from mecanav.tools.extras import install_hint

log = logging.getLogger(__name__)

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9\-.]*$")


class CertsError(ValueError):
    """Certificates that cannot be made as asked, and why."""


def certs_command(
    out_dir: Path, machines: list[str], hosts: list[str], days: int
) -> int:
    """``mecanav certs``: make them, print each path written; 2 with one line
    when they cannot be made (or ``cryptography`` is missing)."""
    try:
        written = make_certs(out_dir, machines, hosts, days)
    except CertsError as err:
        log.error("%s", err)
        return 2
    except ModuleNotFoundError as err:
        log.error("`mecanav certs` needs %r: `%s`", err.name, install_hint(err.name))
        return 2
    for path in written:
        sys.stdout.write(f"{path}\n")
    return 0


def make_certs(
    out_dir: Path,
    machines: list[str],
    hosts: list[str] | None = None,
    days: int = 3650,
) -> list[Path]:
    """Write the CA (unless ``out_dir`` has one) and each machine's pair.

    ``hosts`` (names or IP addresses) are added to every machine
    certificate's subject alternative names, besides the machine's own name,
    ``localhost`` and ``127.0.0.1``, so TLS can check the name it connects to.
    Returns the paths written.
    """
    for machine in machines:
        if not _NAME.match(machine) or machine == "ca":
            raise CertsError(
                f"machine name {machine!r}: expected letters, digits, '-' or '.' "
                "(not 'ca'), as it becomes a file name and a common name"
            )
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    now = datetime.datetime.now(datetime.UTC)
    start, end = (
        now - datetime.timedelta(minutes=5),
        now + datetime.timedelta(days=days),
    )

    def write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
        data = key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        written.append(path)

    def write_cert(path: Path, cert: x509.Certificate) -> None:
        path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        written.append(path)

    ca_pem, ca_key_path = out_dir / "ca.pem", out_dir / "ca.key"
    if ca_pem.exists() and ca_key_path.exists():
        try:
            ca_cert = x509.load_pem_x509_certificate(ca_pem.read_bytes())
            ca_key = serialization.load_pem_private_key(
                ca_key_path.read_bytes(), password=None
            )
        except ValueError as err:
            raise CertsError(f"{out_dir}: cannot reuse the CA there: {err}") from err
    else:
        ca_key = ec.generate_private_key(ec.SECP256R1())
        ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "mecanav CA")])
        ca_cert = (
            x509.CertificateBuilder()
            .subject_name(ca_name)
            .issuer_name(ca_name)
            .public_key(ca_key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start)
            .not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), True)
            .add_extension(
                x509.KeyUsage(
                    digital_signature=True,
                    key_cert_sign=True,
                    crl_sign=True,
                    content_commitment=False,
                    key_encipherment=False,
                    data_encipherment=False,
                    key_agreement=False,
                    encipher_only=False,
                    decipher_only=False,
                ),
                True,
            )
            .add_extension(
                x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), False
            )
            .sign(ca_key, hashes.SHA256())
        )
        write_key(ca_key_path, ca_key)
        write_cert(ca_pem, ca_cert)

    for machine in machines:
        key = ec.generate_private_key(ec.SECP256R1())
        names: list[x509.GeneralName] = []
        for host in dict.fromkeys([machine, "localhost", "127.0.0.1", *(hosts or [])]):
            try:
                names.append(x509.IPAddress(ipaddress.ip_address(host)))
            except ValueError:
                names.append(x509.DNSName(host))
        cert = (
            x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, machine)]))
            .issuer_name(ca_cert.subject)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start)
            .not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), True)
            .add_extension(x509.SubjectAlternativeName(names), False)
            .add_extension(
                x509.ExtendedKeyUsage(
                    [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
                ),
                False,
            )
            .add_extension(
                x509.AuthorityKeyIdentifier.from_issuer_public_key(
                    ca_cert.public_key()
                ),
                False,
            )
            .sign(ca_key, hashes.SHA256())
        )
        write_key(out_dir / f"{machine}.key", key)
        write_cert(out_dir / f"{machine}.pem", cert)
    return written
