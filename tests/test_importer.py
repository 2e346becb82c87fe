"""The OpenSim importer: reproducibility of the committed files and errors on bad input."""

from __future__ import annotations

import pytest
from conftest import SETH_OSIM

from shoulder_pin import import_osim
from shoulder_pin.errors import ModelFileError
from shoulder_pin.model.frozen import default_model_files

needs_reference = pytest.mark.skipif(not SETH_OSIM.is_file(), reason="../shared/reference is not present")


@needs_reference
def test_reimport_reproduces_committed_files(tmp_path):
    paths = import_osim(SETH_OSIM, tmp_path)
    urdf, yaml_file = default_model_files()
    assert paths["urdf"].read_bytes() == urdf.read_bytes()
    assert paths["muscles"].read_bytes() == yaml_file.read_bytes()


@needs_reference
def test_generated_files_carry_attribution(tmp_path):
    paths = import_osim(SETH_OSIM, tmp_path)
    for p in paths.values():
        head = p.read_text()[:1500]
        assert "CC BY 4.0" in head and "Seth" in head and "62205cd879d01f59c9599b6582ec00f9eb2274e0" in head


def test_missing_osim(tmp_path):
    with pytest.raises(ModelFileError, match="not found"):
        import_osim(tmp_path / "none.osim", tmp_path)


def test_not_xml(tmp_path):
    f = tmp_path / "bad.osim"
    f.write_text("this is not xml <")
    with pytest.raises(ModelFileError, match="not a readable OpenSim XML"):
        import_osim(f, tmp_path)


def test_entity_expansion_refused(tmp_path):
    f = tmp_path / "bomb.osim"
    f.write_text('<?xml version="1.0"?><!DOCTYPE x [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;">]>'
                 "<OpenSimDocument><Model name='x'>&b;</Model></OpenSimDocument>")
    with pytest.raises(ModelFileError):
        import_osim(f, tmp_path)


def test_not_a_shoulder_model(tmp_path):
    f = tmp_path / "empty.osim"
    f.write_text("<OpenSimDocument><Model name='x'><JointSet><objects/></JointSet></Model></OpenSimDocument>")
    with pytest.raises(ModelFileError):
        import_osim(f, tmp_path)
