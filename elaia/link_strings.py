"""Link strings in the two forms operators write them: pymavlink's and MAVProxy's (`udpin:0.0.0.0:14550`,
`udpout:HOST:PORT`, `tcp:HOST:5760`, `tcpin:HOST:PORT`, `/dev/ttyUSB0,57600`, `serial:DEVICE:BAUD`) and the URL
form the mission file documents (`udpin://0.0.0.0:14550`, `serial:///dev/ttyUSB0:57600`). Both become the URL
form here, so the mission loader and the link's parser, each checking the URL form, take either.

>>> canonical_link("udpin:0.0.0.0:14550")
'udpin://0.0.0.0:14550'
>>> canonical_link("/dev/ttyUSB0,57600")
'serial:///dev/ttyUSB0:57600'
"""

from __future__ import annotations

import re

SCHEMES = ("udpin", "udpout", "tcp", "tcpin", "serial")
DEFAULT_BAUD = 115200  # pymavlink's, for a serial device named without one
FORMS = (
    "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, DEVICE,BAUD (e.g. /dev/ttyUSB0,57600) "
    "or serial:DEVICE:BAUD, or the URL forms udpin://HOST:PORT, udpout://, tcp://, tcpin://, serial://DEVICE:BAUD"
)
_DEVICE = re.compile(r"^(/dev/\S+?|COM[0-9]+)(?:[,:]([0-9]+))?$")


def canonical_link(text: str) -> str:
    """The URL form of a link string in either form; a string in neither comes back as it was (the parser of
    the URL form then says what is wrong with it)."""
    s = text.strip()
    if "://" in s:
        return s
    device = _DEVICE.match(s)
    if device:  # MAVProxy's --master=/dev/ttyUSB0,57600
        return f"serial://{device[1]}:{device[2] or DEFAULT_BAUD}"
    scheme, sep, rest = s.partition(":")
    if not sep or scheme not in SCHEMES:
        return s
    if scheme == "serial":
        device = _DEVICE.match(rest) or re.match(r"^(\S+?)[,:]([0-9]+)$", rest)
        return f"serial://{device[1]}:{device[2] or DEFAULT_BAUD}" if device else s
    return f"{scheme}://{rest}"
