"""Exceptions of the bag tools."""
import struct

import zstandard
from mcap.exceptions import McapError
from yaml import YAMLError


class BagError(Exception):
    """A bag cannot be written, read or understood; the message names the path."""


#: What the MCAP reader, the decompressors and the YAML parser raise on a truncated or
#: corrupt file: a bad magic, length or offset (struct.error, EOFError, OverflowError and,
#: for a huge length, MemoryError), CRC or UTF-8 (ValueError), an unknown channel id
#: (KeyError), a corrupt zstd (ZstdError) or lz4 (RuntimeError) chunk, unparsable YAML
#: metadata. Caught where a file is read and re-raised as a :class:`BagError` naming it.
DAMAGED = (McapError, OSError, EOFError, ValueError, KeyError, OverflowError, MemoryError,
           RuntimeError, struct.error, zstandard.ZstdError, YAMLError)


def damage(err: BaseException) -> str:
    """One line saying what the library found wrong: ``TypeName: message``."""
    text = " ".join(str(err).split()) or "(no message)"
    if len(text) > 200:
        text = text[:200] + "..."
    return f"{type(err).__name__}: {text}"
