"""The MAVLink 2 signing key: where it comes from, and creating one when there is none.

Order: an explicit key file (`--key FILE`), else the `SKYTWIN_LINK_KEY` environment variable
(64 hex digits, or the path of a key file), else `~/.config/skytwin/link.key`, created on first
use with 32 random bytes and mode 0600. A key file holds 32 raw bytes or 64 hex digits. The path
is logged; the key never is, not even in error messages.
"""

from __future__ import annotations

import logging
import os
import re
import secrets
from pathlib import Path

from skytwin.core.errors import LinkError

log = logging.getLogger(__name__)

KEY_ENV = "SKYTWIN_LINK_KEY"
KEY_BYTES = 32
_HEX64 = re.compile(r"^[0-9a-fA-F]{64}$")
#: a 32-byte file of only hex digits and whitespace is text, not 32 raw bytes
_HEX_OR_SPACE = re.compile(rb"^[0-9a-fA-F\s]+$")


def default_key_path() -> Path:
    """`~/.config/skytwin/link.key` (honours $HOME; resolved at call time, never at import)."""
    return Path.home() / ".config" / "skytwin" / "link.key"


def parse_key(data: bytes, source: str) -> bytes:
    """32 raw bytes, or 64 hex digits (surrounding whitespace allowed), from `source` (named in errors).

    32 bytes that are all hex digits and whitespace are refused as a truncated hex key: random raw bytes
    are never all hex text (odds below 1e-30).
    """
    if len(data) == KEY_BYTES:
        if _HEX_OR_SPACE.match(data):  # 31 hex digits + a newline is 32 bytes, but a cut-off hex key
            raise LinkError(f"{source}: a truncated hex key ({len(data.strip())} hex digits; a hex key has 64)")
        return bytes(data)
    text = data.strip()
    if _HEX64.match(text.decode("ascii", errors="replace")):
        return bytes.fromhex(text.decode("ascii"))
    raise LinkError(f"{source}: not a signing key (expected 32 raw bytes or 64 hex digits, got {len(data)} bytes)")


def read_key_file(path: str | Path) -> bytes:
    path = Path(path).expanduser()
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise LinkError(f"signing key file {path} does not exist") from None
    except OSError as error:
        raise LinkError(f"signing key file {path}: cannot read ({error.strerror})") from None
    mode = path.stat().st_mode & 0o077
    if mode:
        log.warning("signing key file %s is readable by group/others (mode %o); chmod 600 it", path, mode | 0o600)
    log.info("MAVLink signing key from %s", path)
    return parse_key(data, f"signing key file {path}")


def create_key_file(path: Path) -> bytes:
    """Write 32 fresh random bytes to `path` with mode 0600 (exclusive create) and return them."""
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    key = secrets.token_bytes(KEY_BYTES)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        return read_key_file(path)
    except OSError as error:
        raise LinkError(f"cannot create signing key file {path} ({error.strerror})") from None
    with os.fdopen(fd, "wb") as handle:
        handle.write(key)
    log.info("created a new MAVLink signing key at %s (mode 0600); copy it to the other end of the link", path)
    return key


def load_key(key_file: str | Path | None = None, environ: dict[str, str] | None = None,
             default_path: Path | None = None) -> bytes:
    """The link's 32-byte signing key, by the order in the module docstring."""
    if key_file is not None:
        return read_key_file(key_file)
    env = os.environ if environ is None else environ
    value = env.get(KEY_ENV)
    if value:
        if _HEX64.match(value.strip()):
            log.info("MAVLink signing key from $%s", KEY_ENV)
            return bytes.fromhex(value.strip())
        if Path(value).expanduser().is_file():
            return read_key_file(value)
        raise LinkError(f"${KEY_ENV} is set but is neither 64 hex digits nor the path of an existing key file")
    path = default_key_path() if default_path is None else default_path
    if path.exists():
        return read_key_file(path)
    return create_key_file(path)


def resolve_key(key_file: str | Path | None, no_signing: bool) -> bytes | None:
    """The CLI's choice: None (signing off) only when `--no-signing` was given explicitly."""
    if no_signing:
        if key_file is not None:
            raise LinkError(f"--no-signing and --key {key_file} contradict each other; pick one")
        log.warning("MAVLink signing is OFF (--no-signing): anyone on the network can inject messages")
        return None
    return load_key(key_file)
