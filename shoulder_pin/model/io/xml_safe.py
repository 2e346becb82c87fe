"""The one way model XML files (URDF, OpenSim ``.osim``) are parsed: :mod:`defusedxml`, no DOCTYPE.

A model file never needs a document type declaration, and one is the only way in for entity expansion
("billion laughs") and external references, so any DOCTYPE is refused before anything else reads the
file — Pinocchio's own URDF parser (urdfdom, TinyXML) included.
"""

from __future__ import annotations

from pathlib import Path
from xml.etree.ElementTree import Element, ParseError

import defusedxml
import defusedxml.ElementTree as SafeET

from shoulder_pin.errors import ModelFileError

__all__ = ["parse_model_xml"]


def parse_model_xml(raw: bytes, path: str | Path, what: str = "XML") -> Element:
    """Parse the bytes of a model file; DOCTYPE declarations and entities are refused.

    Args:
        raw: the file's content.
        path: the file, for messages.
        what: the kind of file, for messages ("URDF", "OpenSim XML").

    Raises:
        ModelFileError: "DOCTYPE/entities are not allowed in model files: PATH", or the file is not
            well-formed XML.
    """
    try:
        return SafeET.fromstring(raw, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except defusedxml.DefusedXmlException:
        raise ModelFileError(f"DOCTYPE/entities are not allowed in model files: {path}") from None
    except (ParseError, ValueError, UnicodeError) as exc:
        raise ModelFileError(f"{path}: not a readable {what} file ({exc})") from None
