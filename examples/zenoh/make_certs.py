"""Make the example's TLS files: a CA and a router certificate for 127.0.0.1 / localhost (docs/zenoh.md §4).

    python examples/zenoh/make_certs.py [DIR]      (default: examples/zenoh/certs; needs the `cryptography` package)

Writes DIR/ca.pem (give it to every client as `root_ca_certificate`), DIR/router.pem and DIR/router.key (the
router's `listen_certificate` / `listen_private_key`, key file mode 0600). For a test or a trial on one machine:
a deployment uses its own CA and names the router's real address in the certificate.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import sys
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

VALID_DAYS = 30


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def make_certs(out: Path) -> None:
    """Write ca.pem, router.pem and router.key into `out` (created if missing)."""
    out.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.UTC)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = (x509.CertificateBuilder().subject_name(_name("avvms example CA")).issuer_name(_name("avvms example CA"))
          .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
          .not_valid_before(now - datetime.timedelta(minutes=5)).not_valid_after(now + datetime.timedelta(VALID_DAYS))
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                       content_commitment=False, key_encipherment=False, data_encipherment=False,
                                       key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    router_key = ec.generate_private_key(ec.SECP256R1())
    router = (x509.CertificateBuilder().subject_name(_name("avvms-router")).issuer_name(ca.subject)
              .public_key(router_key.public_key()).serial_number(x509.random_serial_number())
              .not_valid_before(now - datetime.timedelta(minutes=5))
              .not_valid_after(now + datetime.timedelta(VALID_DAYS))
              .add_extension(x509.SubjectAlternativeName([x509.DNSName("localhost"),
                                                          x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]),
                             critical=False)
              .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
              .add_extension(x509.ExtendedKeyUsage([x509.oid.ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
              .sign(ca_key, hashes.SHA256()))
    (out / "ca.pem").write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    (out / "router.pem").write_bytes(router.public_bytes(serialization.Encoding.PEM))
    key = router_key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                   serialization.NoEncryption())
    fd = os.open(out / "router.key", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        os.fchmod(fd, 0o600)  # also when the file existed with another mode
        f.write(key)


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent / "certs"
    make_certs(target)
    print(f"wrote {target}/ca.pem, router.pem, router.key")
