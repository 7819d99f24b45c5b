"""Per-process signatures: what tells the live planner apart from another holder of its
certificate.

Mutual TLS and the access policy (:mod:`bridge.access`) say *which role* published a message,
not *which process*: any peer holding the planner's certificate (a second planner PC, a buggy
tool, a compromised one) can publish plans and heartbeats under the live planner's boot id,
which it learns from the heartbeats it receives. So a planner process signs everything it
publishes with an Ed25519 key made at its start, and its boot id is the key's fingerprint:

* boot id = the first :data:`SIGNED_BOOT_LEN` hex digits of SHA-256(public key) (a *signed*
  boot id; the random ids of :func:`bridge.liveness.new_boot_id` are shorter, so the two
  never mix);
* every message carries, in the Zenoh attachment, the raw public key (32 bytes) and the
  signature of the payload bytes (64 bytes).

A receiver checks that the key hashes to the claimed boot id and that the signature holds.
Someone who only holds the certificate cannot sign for a boot id they did not make, so they
can neither keep a dead planner "alive" nor slip a plan in under its name; making a boot of
their own is a new planner process, which the device follows only after the live one has
been silent past its timeout (then PLANNER_LOST latches, as for any planner restart). Messages
under a non-signed boot id are the older, unsigned kind: the device takes them as before
(tests, third-party planners), but never under a signed id. No control math here.
"""

from __future__ import annotations

import hashlib
import string
import threading
from collections import OrderedDict

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat

SIGNED_BOOT_LEN = 16
"""Hex digits of a signed boot id (64 bits of the key's SHA-256) [-]."""
KEY_BYTES = 32
"""Raw Ed25519 public key [bytes]."""
SIG_BYTES = 64
"""Ed25519 signature [bytes]."""
ATTACHMENT_BYTES = KEY_BYTES + SIG_BYTES
"""The attachment of a signed message: public key, then signature [bytes]."""
KEYS_CACHED = 16
"""Public keys kept decoded (the most recently verified) [-]."""

_HEX = frozenset(string.hexdigits.lower())


def boot_of(public: bytes) -> str:
    """The signed boot id of raw public key ``public``."""
    return hashlib.sha256(public).hexdigest()[:SIGNED_BOOT_LEN]


def is_signed_boot(boot: str) -> bool:
    """Whether ``boot`` has the form of a signed boot id (then only its key may sign for it)."""
    return len(boot) == SIGNED_BOOT_LEN and set(boot) <= _HEX


class BootSigner:
    """The signing key of one process start; :attr:`boot` is its signed boot id."""

    def __init__(self) -> None:
        self._key = Ed25519PrivateKey.generate()
        self.public = self._key.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)
        """Raw public key (32 bytes)."""
        self.boot = boot_of(self.public)
        """Signed boot id of this process start."""

    def attachment(self, payload: bytes) -> bytes:
        """The attachment that proves ``payload`` comes from this process."""
        return self.public + self._key.sign(payload)


class SignatureCheck:
    """Verifies signed messages (thread-safe; decoded keys cached, at most :data:`KEYS_CACHED`)."""

    def __init__(self) -> None:
        self._keys: OrderedDict[bytes, Ed25519PublicKey] = OrderedDict()
        self._lock = threading.Lock()

    def valid(self, boot: str, payload: bytes, attachment: bytes | None) -> bool:
        """Whether ``payload`` may stand under ``boot``: True for a non-signed boot id (the
        older kind, nothing to check); for a signed one, only with an attachment whose key
        hashes to ``boot`` and whose signature of ``payload`` holds."""
        if not is_signed_boot(boot):
            return True
        if attachment is None or len(attachment) != ATTACHMENT_BYTES:
            return False
        public, sig = attachment[:KEY_BYTES], attachment[KEY_BYTES:]
        if boot_of(public) != boot:
            return False
        try:
            self._key(public).verify(sig, payload)
        except (InvalidSignature, ValueError):
            return False
        return True

    def _key(self, public: bytes) -> Ed25519PublicKey:
        with self._lock:
            key = self._keys.get(public)
            if key is not None:
                self._keys.move_to_end(public)
                return key
        key = Ed25519PublicKey.from_public_bytes(public)
        with self._lock:
            self._keys[public] = key
            while len(self._keys) > KEYS_CACHED:
                self._keys.popitem(last=False)
        return key
