"""An .osim file's XML tree as OpenSim itself reads it, for the files strict XML parsers refuse.

OpenSim reads its files with SimTK::Xml (simbody, built on TinyXML), which is more lenient than
:mod:`xml.etree`'s namespace-aware parser in two ways that real files rely on:

* **``::`` in an element name.** OpenSim 3.x wrote nested classes by their C++ names, e.g.
  ``<HuntCrossleyForce::ContactParametersSet>`` in the gait9dof18musc, gait14dof22musc and
  hop8dof9musc models that ``pip download --no-deps osim-rl==3.0.11`` brings. A colon is allowed in an
  XML 1.0 name; it is only the namespace layer (ElementTree's default) that refuses a name with two.
  Here expat runs without namespace processing, so the name stays as written.
* **A comment containing ``<!--`` or ``--``.** A commented-out block whose inner comment closes it
  (``<!--`` ... ``<!--Markers in the model.-->`` in ue_RL.osim) ends, for TinyXML, at the first
  ``-->``; strict XML forbids ``--`` inside a comment. Here every comment is removed up to its first
  ``-->`` before parsing (its newlines kept, so that error lines stay the file's own).

Everything else must be well-formed XML, as for OpenSim (an error names the line and column).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import xml.parsers.expat as expat

__all__ = ["parse_osim_xml", "OsimXmlError"]

#: A comment as TinyXML ends it: from ``<!--`` to the first ``-->``.
_COMMENT = re.compile(rb"<!--.*?-->", re.S)


class OsimXmlError(ValueError):
    """The file is not XML that OpenSim could read (the message names the line and column)."""


def _blank(match: re.Match) -> bytes:
    return b"\n" * match.group().count(b"\n")  # keep the line numbers of what follows


def parse_osim_xml(data: bytes) -> ET.Element:
    """The root element of the .osim document ``data`` (its bytes), parsed as OpenSim parses it (module
    docstring): comments dropped up to their first ``-->``, element names kept as written (``A::B``).
    Raises :class:`OsimXmlError` naming the line and column of what is not well-formed."""
    text = _COMMENT.sub(_blank, data)
    builder = ET.TreeBuilder()
    parser = expat.ParserCreate()  # no namespace_separator: names with colons are kept whole
    parser.buffer_text = True
    parser.StartElementHandler = builder.start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(text, True)
    except expat.ExpatError as exc:
        raise OsimXmlError(f"{expat.ErrorString(exc.code)}: line {exc.lineno}, column {exc.offset}") from None
    return builder.close()
