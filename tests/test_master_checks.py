"""The master checks what it is given: hand-made hostile SSPs (written with zipfile from
EmffProposed.ssp, one per case of :data:`CASES`) each give one line of MasterError naming the
archive and the element, in the master and through the CLI (exit status 1, no traceback); so do
``swap``, parameter overrides and a bounded fuzz of random SSD and SSV edits. Nothing is loaded from
outside the archive and nothing written outside the extraction folder; the extraction folders are
gone after a failed constructor, a closed master that never ran, a run's normal or failed exit and a
run ended by SIGTERM or SIGINT (the CLI's handlers stop it between steps).
"""
from __future__ import annotations

import io
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from cosim.algorithm.contracts import Contract
from cosim.algorithm.master import Master
from cosim.errors import MasterError
from cosim.ssp.names import NS, SSD, q
from emff_system import cli
from emff_system.contract import role_contracts

ROOT = Path(__file__).resolve().parents[1]
PLANT_SSV = "resources/maintenance/plant.ssv"
PLANT_FMU = "resources/OrbitPlant.fmu"


# -- writing hostile archives -----------------------------------------------------------------

def rewrite(base: Path, out: Path, ssd=None, members: dict | None = None, drop=()) -> Path:
    """``base`` with the SSD edited by ``ssd(root)`` (ElementTree, in place), ``members`` (name or
    ZipInfo → bytes) added or replacing, ``drop`` left out."""
    members = members or {}
    names = {m.filename if isinstance(m, zipfile.ZipInfo) else m for m in members}
    with zipfile.ZipFile(base) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            if item.filename in drop or item.filename in names:
                continue
            data = src.read(item)
            if item.filename == SSD and ssd is not None:
                root = ET.fromstring(data)
                ssd(root)
                data = ET.tostring(root, xml_declaration=True, encoding="UTF-8")
            dst.writestr(item.filename, data)
        for name, data in members.items():
            dst.writestr(name, data)
    return out


def text_edit(base: Path, out: Path, member: str, old: str, new: str, count: int = 1) -> Path:
    """``base`` with ``old`` replaced by ``new`` in the text of ``member``."""
    with zipfile.ZipFile(base) as src:
        text = src.read(member).decode()
    assert old in text, (member, old)
    return rewrite(base, out, members={member: text.replace(old, new, count).encode()})


def in_ssv(old: str, new: str):
    """A case's builder: plant.ssv with ``old`` replaced by ``new``."""
    return lambda tmp, base: text_edit(base, tmp / "h.ssp", PLANT_SSV, old, new)


def in_ssd(old: str, new: str):
    """A case's builder: the SSD's text with ``old`` replaced by ``new``."""
    return lambda tmp, base: text_edit(base, tmp / "h.ssp", SSD, old, new)


AC = '<ssv:Real value="25.132741228718345" />'   # plant.ac_frequency in plant.ssv
PLANT_R = '<ssd:Connector name="r[1,1]" kind="output">'   # the first r[1,1] output: the plant's
PLANT_R_UNIT = f'{PLANT_R}\n            <ssc:Real unit="m" />'


def components(root):
    return {c.get("name"): c for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS)}


def connections(root):
    return root.find("ssd:System/ssd:Connections", NS)


def ending_at(root, element: str, connector: str):
    return next(c for c in connections(root) if (c.get("endElement"), c.get("endConnector")) == (element, connector))


def fmu_with(base: Path, member: str, extra: dict, drop=()) -> bytes:
    """The FMU ``member`` of ``base`` with ``extra`` members (name → bytes) added or replacing,
    ``drop`` left out."""
    with zipfile.ZipFile(base) as ssp:
        data = ssp.read(member)
    source = Path(tempfile.mkdtemp()) / "in.fmu"
    source.write_bytes(data)
    out = source.with_name("out.fmu")
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            if item.filename not in extra and item.filename not in drop:
                dst.writestr(item, src.read(item))
        for name, content in extra.items():
            dst.writestr(name if isinstance(name, zipfile.ZipInfo) else zipfile.ZipInfo(name), content)
    data = out.read_bytes()
    shutil.rmtree(source.parent)
    return data


def _model_exchange(base: Path) -> bytes:
    """The plant's model description with ModelExchange in place of CoSimulation."""
    with zipfile.ZipFile(base) as ssp, zipfile.ZipFile(io.BytesIO(ssp.read(PLANT_FMU))) as fmu:
        text = fmu.read("modelDescription.xml").decode()
    return re.sub(r"<CoSimulation [^>]*/>", '<ModelExchange modelIdentifier="OrbitPlant" />', text).encode()


def symlink(name: str, target: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info


def outside_fmu(tmp: Path, base: Path) -> Path:
    """A real FMU outside the archive (it would load, were the master to follow the path)."""
    target = tmp / "outside" / "OrbitPlant.fmu"
    target.parent.mkdir(exist_ok=True)
    with zipfile.ZipFile(base) as ssp:
        target.write_bytes(ssp.read(PLANT_FMU))
    return target


def with_source(source):
    def edit(root):
        components(root)["plant"].set("source", source)
    return edit


def experiment(**attributes):
    def edit(root):
        for key, value in attributes.items():
            root.find("ssd:DefaultExperiment", NS).set(key, value)
    return edit


def annotation(**attributes):
    def edit(root):
        for key, value in attributes.items():
            root.find("ssd:Annotations/ssc:Annotation/Master", NS).set(key, value)
    return edit


def plant_parameter(name: str, element: str) -> dict:
    """plant.ssv with one more parameter ``<ssv:Parameter name=name>element</ssv:Parameter>``."""
    def build(base):
        with zipfile.ZipFile(base) as src:
            text = src.read(PLANT_SSV).decode()
        added = f'<ssv:Parameter name="{name}">{element}</ssv:Parameter></ssv:Parameters>'
        return {PLANT_SSV: text.replace("</ssv:Parameters>", added).encode()}
    return build


def _nested_system(root):
    elements = root.find("ssd:System/ssd:Elements", NS)
    ET.SubElement(elements, q("ssd:System"), name="inner")


def _empty(root):
    system = root.find("ssd:System", NS)
    for part in ("ssd:Elements", "ssd:Connections"):
        system.remove(system.find(part, NS))
    root.remove(root.find("ssd:Annotations", NS))


def _duplicate(root):
    components(root)["allocator"].set("name", "controller")


def _transformation(root):
    ET.SubElement(ending_at(root, "controller", "r[1,1]"), q("ssc:LinearTransformation"), factor="2")


def _binding(**attributes):
    def edit(root):
        binding = components(root)["plant"].find("ssd:ParameterBindings/ssd:ParameterBinding", NS)
        for key, value in attributes.items():
            binding.set(key, value)
    return edit


def _inline_binding(root):
    bindings = components(root)["plant"].find("ssd:ParameterBindings", NS)
    values = ET.SubElement(ET.SubElement(bindings, q("ssd:ParameterBinding")), q("ssd:ParameterValues"))
    parameters = ET.SubElement(ET.SubElement(values, q("ssv:ParameterSet"), version="1.0", name="inline"),
                               q("ssv:Parameters"))
    ET.SubElement(ET.SubElement(parameters, q("ssv:Parameter"), name="h[1,1]"), q("ssv:Real"), value="0.5")


def _connection_from(element, connector, end=("controller", "r[1,1]")):
    def edit(root):
        c = ending_at(root, *end)
        c.set("startElement", element)
        c.set("startConnector", connector)
    return edit


def _into_output(root):
    c = ending_at(root, "controller", "r[1,1]")
    c.set("endElement", "plant")
    c.set("endConnector", "v[1,1]")


def _fed_twice(root):
    ET.SubElement(connections(root), q("ssd:Connection"), startElement="plant", startConnector="r[2,1]",
                  endElement="controller", endConnector="r[1,1]")


def _unconnect(element, prefix):
    def edit(root):
        for c in [c for c in connections(root)
                  if c.get("endElement") == element and c.get("endConnector").startswith(prefix)]:
            connections(root).remove(c)
    return edit


def _zip_slip_ssp(tmp, base):
    """An SSP whose plant FMU carries a member that climbs out of the extraction folder."""
    return rewrite(base, tmp / "h.ssp", members={PLANT_FMU: fmu_with(base, PLANT_FMU, {"../../evil.txt": b"x"})})


def _corrupt_member(tmp, base):
    """The SSD's compressed bytes damaged (CRC error on reading)."""
    out = rewrite(base, tmp / "h.ssp")
    data = bytearray(out.read_bytes())
    with zipfile.ZipFile(out) as archive:
        info = archive.getinfo(SSD)
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 200
    data[start:start + 50] = bytes(50)
    out.write_bytes(bytes(data))
    return out


# Every case: id → (build(tmp, base) → the hostile SSP, the error's pattern).
CASES = {
    # the archive
    "not a zip": (lambda tmp, base: _written(tmp / "h.ssp", b"PK not really"),
                  r"h\.ssp: not a readable SSP archive \(File is not a zip file\)"),
    "no SSD": (lambda tmp, base: rewrite(base, tmp / "h.ssp", drop=(SSD,)),
               r"the system structure SystemStructure\.ssd is not in the archive"),
    "SSD not XML": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members={SSD: b"<ssd:System name='x'>"}),
                    r"SystemStructure\.ssd is not well-formed XML \(.*line 1"),
    "SSD with a DTD": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members={SSD: b'<?xml version="1.0"?><!DOCTYPE '
                       b'x [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]><x>&b;</x>'}),
                       r"SystemStructure\.ssd has a document type declaration"),
    "SSD schema": (in_ssd('version="1.0"', 'version="one"'),
                   r"SystemStructure\.ssd fails the SSP 1\.0 schema: ERROR \(line 2, .*version"),
    "SSD damaged": (_corrupt_member, r"SystemStructure\.ssd cannot be read \((Bad CRC-32|Error -3)"),
    # component sources
    "absolute source": (lambda tmp, base: rewrite(base, tmp / "h.ssp", with_source(str(outside_fmu(tmp, base)))),
                        r"component plant: FMU '/.*OrbitPlant\.fmu' is not a path relative to the archive"),
    "../ source": (lambda tmp, base: (outside_fmu(tmp, base), rewrite(base, tmp / "h.ssp", with_source(
                   "../outside/OrbitPlant.fmu")))[1], r"FMU '\.\./outside/OrbitPlant\.fmu' lies outside the archive"),
    "climbing source": (lambda tmp, base: rewrite(base, tmp / "h.ssp", with_source("resources/../../x.fmu")),
                        r"FMU 'resources/\.\./\.\./x\.fmu' lies outside the archive"),
    "file URI source": (lambda tmp, base: rewrite(base, tmp / "h.ssp", with_source(
                        outside_fmu(tmp, base).as_uri())), r"FMU 'file:///.*' is not a path relative to the archive"),
    "http source": (lambda tmp, base: rewrite(base, tmp / "h.ssp", with_source("https://example.org/OrbitPlant.fmu")),
                    r"FMU 'https://example\.org/OrbitPlant\.fmu' is not a path relative"),
    "symlink source": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members={
                       symlink(PLANT_FMU, str(outside_fmu(tmp, base))): str(outside_fmu(tmp, base)).encode()}),
                       r"component plant: FMU resources/OrbitPlant\.fmu is a symbolic link"),
    "missing source": (lambda tmp, base: rewrite(base, tmp / "h.ssp", with_source("resources/Missing.fmu")),
                       r"component plant: FMU resources/Missing\.fmu is not in the archive"),
    # component FMUs
    "FMU not a zip": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members={PLANT_FMU: b"not an FMU"}),
                      r"component plant: resources/OrbitPlant\.fmu is not an FMU \(File is not a zip file\)"),
    "FMU without model description": (
        lambda tmp, base: rewrite(base, tmp / "h.ssp", members={PLANT_FMU: _zip({"readme.txt": b"hi"})}),
        r"component plant: resources/OrbitPlant\.fmu is not an FMU \(no modelDescription\.xml\)"),
    "FMU bad model description": (
        lambda tmp, base: rewrite(base, tmp / "h.ssp", members={PLANT_FMU: fmu_with(
            base, PLANT_FMU, {"modelDescription.xml": b"<fmiModelDescription"})}),
        r"component plant: resources/OrbitPlant\.fmu cannot be loaded: "),
    "FMU without binary": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members={PLANT_FMU: fmu_with(
                           base, PLANT_FMU, {}, drop=("binaries/linux64/OrbitPlant.so",))}),
                           r"component plant: resources/OrbitPlant\.fmu cannot be loaded: "
                           r".* binaries/linux64/OrbitPlant\.so"),
    "FMU model exchange only": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members={PLANT_FMU: fmu_with(
                                base, PLANT_FMU, {"modelDescription.xml": _model_exchange(base)})}),
                                r"component plant: resources/OrbitPlant\.fmu: OrbitPlant is not a co-simulation FMU"),
    "FMU zip slip": (_zip_slip_ssp, r"h\.ssp: component plant: resources/OrbitPlant\.fmu: member '\.\./\.\./evil\.txt' "
                                    r"would be written outside the extraction folder$"),
    "FMU symlink member": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members={PLANT_FMU: fmu_with(
                           base, PLANT_FMU, {symlink("resources/link", "/etc/passwd"): b"/etc/passwd"})}),
                           r"member 'resources/link' is a symbolic link"),
    # the structure
    "no components": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _empty), r"h\.ssp: the system has no components"),
    "duplicate names": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _duplicate),
                        r"two components are named 'controller'"),
    "nested system": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _nested_system),
                      r"element 'inner' is a System: the master runs flat systems of FMU components only"),
    "component type": (lambda tmp, base: rewrite(base, tmp / "h.ssp", lambda root: components(root)["plant"].set(
                       "type", "application/x-ssp-package")),
                       r"component 'plant' has type 'application/x-ssp-package'"),
    "unknown element": (lambda tmp, base: rewrite(base, tmp / "h.ssp", lambda root: ending_at(
                        root, "controller", "r[1,1]").set("startElement", "plant2")),
                        r"connection plant2\.r\[1,1\] -> controller\.r\[1,1\]: no component 'plant2' \(components: "
                        r"controller, allocator, plant\)"),
    "unknown connector": (lambda tmp, base: rewrite(base, tmp / "h.ssp", lambda root: ending_at(
                          root, "controller", "r[1,1]").set("endConnector", "q[1,1]")),
                          r"connection plant\.r\[1,1\] -> controller\.q\[1,1\]: component controller declares no "
                          r"connector 'q\[1,1\]'"),
    "system connector": (lambda tmp, base: rewrite(base, tmp / "h.ssp", lambda root: ending_at(
                         root, "controller", "r[1,1]").attrib.pop("startElement")),
                         r"connection r\[1,1\] -> controller\.r\[1,1\] uses a connector of the system itself"),
    "connector unit": (in_ssd(PLANT_R_UNIT, PLANT_R_UNIT.replace('"m"', '"km"')),
                       r"component plant: connector r\[1,1\] declares unit 'km', but it is in 'm' of OrbitPlant"),
    "connector kind": (in_ssd(PLANT_R, PLANT_R.replace("output", "parameter")),
                       r"component plant: connector r\[1,1\] declares kind 'parameter', but it is an output of "
                       r"OrbitPlant"),
    "transformation": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _transformation),
                       r"connection plant\.r\[1,1\] -> controller\.r\[1,1\] has a LinearTransformation"),
    # default experiment and annotation
    "stopTime text": (lambda tmp, base: rewrite(base, tmp / "h.ssp", experiment(stopTime="soon")),
                      r"SystemStructure\.ssd fails the SSP 1\.0 schema: .*stopTime.*'soon'"),
    "stopTime NaN": (lambda tmp, base: rewrite(base, tmp / "h.ssp", experiment(stopTime="NaN")),
                     r"DefaultExperiment: stopTime = 'NaN' is not a finite number"),
    "stopTime before start": (lambda tmp, base: rewrite(base, tmp / "h.ssp", experiment(startTime="10", stopTime="5")),
                              r"DefaultExperiment: stopTime = 5 s is not after startTime = 10 s"),
    "stepSize 0": (lambda tmp, base: rewrite(base, tmp / "h.ssp", annotation(stepSize="0")),
                   r"annotation org\.emff-fmi\.master: stepSize = '0' is not a finite positive number"),
    "stepSize NaN": (lambda tmp, base: rewrite(base, tmp / "h.ssp", annotation(stepSize="nan")),
                     r"stepSize = 'nan' is not a finite positive number"),
    "stepSize text": (lambda tmp, base: rewrite(base, tmp / "h.ssp", annotation(stepSize="fast")),
                      r"stepSize = 'fast' is not a finite positive number"),
    "order unknown": (lambda tmp, base: rewrite(base, tmp / "h.ssp", annotation(order="controller allocator plant2")),
                      r"order 'controller allocator plant2' names no component 'plant2' and leaves out plant"),
    "open input of no component": (lambda tmp, base: rewrite(base, tmp / "h.ssp",
                                                             annotation(openInputs="plant.mu_dc pump.x")),
                                   r"openInputs names 'pump\.x', not component\.input of a component \(controller, "),
    "order twice": (lambda tmp, base: rewrite(base, tmp / "h.ssp", annotation(order="plant allocator plant")),
                    r"order 'plant allocator plant' names plant more than once and leaves out controller"),
    # parameter bindings
    "binding prefix": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _binding(prefix="plant.")),
                       r"component plant: parameter binding has prefix 'plant\.'"),
    "binding outside": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _binding(source="../plant.ssv")),
                        r"component plant: parameter binding '\.\./plant\.ssv' lies outside the archive"),
    "binding missing": (lambda tmp, base: rewrite(base, tmp / "h.ssp", drop=(PLANT_SSV,)),
                        r"parameter binding resources/maintenance/plant\.ssv is not in the archive"),
    "SSV not XML": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members={PLANT_SSV: b"<ssv:ParameterSet"}),
                    r"resources/maintenance/plant\.ssv is not well-formed XML"),
    "Real 'abc'": (in_ssv('value="25.132741228718345"', 'value="abc"'),
                   r"resources/maintenance/plant\.ssv fails the SSP 1\.0 schema: .*'abc' is not a valid value"),
    "Integer 2.5": (in_ssv('<ssv:Integer value="5" />', '<ssv:Real value="2.5" />'),
                    r"resources/maintenance/plant\.ssv: plant\.rw_count = 2\.5 is not an Integer value"),
    "Integer too large": (in_ssv('<ssv:Integer value="5" />', '<ssv:Real value="3e9" />'),
                          r"plant\.rw_count = 3000000000\.0 is not an Integer value \(a whole number within 32 bits\)"),
    "Boolean for Real": (in_ssv(AC, '<ssv:Boolean value="true" />'),
                         r"plant\.ssv: plant\.ac_frequency = True \(bool\) is not a Real value"),
    "String for Real": (in_ssv(AC, '<ssv:String value="fast" />'),
                        r"plant\.ac_frequency = 'fast' \(str\) is not a Real value"),
    "binding unit": (in_ssv(AC, AC.replace(" />", ' unit="Hz" />')),
                     r"plant\.ssv: plant\.ac_frequency = 25\.132741228718345 Hz, but OrbitPlant takes it in rad/s"),
    "binding to an output": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members=plant_parameter(
                             "r[1,1]", '<ssv:Real value="1.0" />')(base)),
                             r"h\.ssp: resources/maintenance/plant\.ssv: plant\.r\[1,1\] is an output of OrbitPlant, "
                             r"not a parameter"),
    "binding to an input": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members=plant_parameter(
                            "mu_dc[1,1]", '<ssv:Real value="1.0" />')(base)),
                            r"plant\.ssv: plant\.mu_dc\[1,1\] is an input of OrbitPlant, not a parameter"),
    "inline binding to an output": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _inline_binding),
                                    r"h\.ssp: SystemStructure\.ssd: plant\.h\[1,1\] is an output of OrbitPlant"),
    "binding to nothing": (lambda tmp, base: rewrite(base, tmp / "h.ssp", members=plant_parameter(
                           "mass_total", '<ssv:Real value="1.0" />')(base)),
                           r"plant \(OrbitPlant\) has no parameter mass_total, bound in the SSP"),
    # connections against the FMUs
    "into an output": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _into_output),
                       r"connection plant\.r\[1,1\] -> plant\.v\[1,1\]: plant\.v\[1,1\] is an output of OrbitPlant; "
                       r"a connection ends at an input"),
    "from an input": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _connection_from(
                      "allocator", "f_cmd[1,1]", end=("plant", "mu_sin[1,1]"))),
                      r"allocator\.f_cmd\[1,1\] is an input of DipoleAllocator; a connection starts at an output"),
    "unit mismatch": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _connection_from("plant", "v[1,1]")),
                      r"connection plant\.v\[1,1\] -> controller\.r\[1,1\]: units differ, plant\.v\[1,1\] is in "
                      r"'m/s', controller\.r\[1,1\] in 'm'"),
    "type mismatch": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _connection_from(
                      "allocator", "status", end=("plant", "mu_sin[1,1]"))),
                      r"allocator\.status is an Integer, plant\.mu_sin\[1,1\] a Real"),
    "fed twice": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _fed_twice),
                  r"input controller\.r\[1,1\] is fed more than once: from plant\.r\[1,1\] and from plant\.r\[2,1\]"),
    "required input unconnected": (lambda tmp, base: rewrite(base, tmp / "h.ssp", _unconnect("controller", "r[2,")),
                                   r"controller \(EmffController\) inputs r\[2,1\]\.\.\[2,3\] are not connected "
                                   r"\(required by the controller contract"),
}


def _written(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _zip(members: dict) -> bytes:
    """A zip archive's bytes, of ``members`` (name → bytes)."""
    path = Path(tempfile.mkdtemp()) / "z.zip"
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    data = path.read_bytes()
    shutil.rmtree(path.parent)
    return data


@pytest.fixture
def private_tmp(tmp_path, monkeypatch) -> Path:
    """A temporary folder of this test's own for the master's extraction folders."""
    folder = tmp_path / "tmpdir"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob("emff_master_*"))


@pytest.mark.parametrize("case", CASES)
def test_hostile_ssp_gives_one_clear_line(case, ssp_dir, tmp_path, private_tmp, capsys):
    build, pattern = CASES[case]
    hostile = build(tmp_path, ssp_dir / "EmffProposed.ssp")
    with pytest.raises(MasterError) as error:
        Master(hostile, contracts=role_contracts())
    message = str(error.value)
    assert "\n" not in message and re.search(pattern, message), message
    assert message.startswith(str(hostile)) and message.count(str(hostile)) == 1, message   # names the archive once
    assert leftovers(private_tmp) == []                        # the failed constructor removed its folder
    assert not list(tmp_path.rglob("evil.txt"))                # nothing written outside it
    capsys.readouterr()
    status = cli.main(["run", str(hostile), "--stop-time", "1", "-o", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 1 and err[-1] == f"error: {message}", err
    assert leftovers(private_tmp) == []


def test_swap_reads_with_the_same_checks(ssp_dir, tmp_path, private_tmp):
    """``swap`` refuses a hostile SSP with the master's line (here: a schema error, an unknown element)."""
    from emff_system.swap import swap_ssp

    for case in ("SSD schema", "unknown element", "Real 'abc'", "duplicate names"):
        build, pattern = CASES[case]
        hostile = build(tmp_path, ssp_dir / "EmffProposed.ssp")
        with pytest.raises(MasterError, match=pattern) as error:
            swap_ssp(hostile, {"allocator": ssp_dir.parent / "DipoleAllocator.fmu"}, tmp_path / "out.ssp")
        assert "\n" not in str(error.value)
    assert leftovers(private_tmp) == []


def test_only_inputs_not_declared_open_warn_when_unconnected(ssp_dir, tmp_path, private_tmp, capsys):
    """The stock systems declare the inputs meant to stay unconnected (the SSP annotation's
    openInputs): nothing printed. An input left unconnected that is not declared open is one
    warning line per component."""
    for system in ("EmffProposed", "EmffConventional", "EmffUnloading"):
        with Master(ssp_dir / f"{system}.ssp", contracts=role_contracts()) as master:
            assert master.notes == [] and master.warnings == [], system
    assert capsys.readouterr().err == ""
    hostile = rewrite(ssp_dir / "EmffProposed.ssp", tmp_path / "h.ssp", _unconnect("plant", "hdot_cmd[2,"))
    with Master(hostile) as master:
        assert master.warnings == ["plant (OrbitPlant) inputs hdot_cmd[2,1]..[2,3] are not connected: they keep "
                                   "their start values"]
    assert capsys.readouterr().err.splitlines() == [f"warning: {master.warnings[0]}"]
    with Master(hostile, log_level=5) as master:   # above warnings: kept, not printed
        assert len(master.warnings) == 1
    assert capsys.readouterr().err == ""
    undeclared = rewrite(ssp_dir / "EmffProposed.ssp", tmp_path / "u.ssp", annotation(openInputs="plant.mu_dc[1,1]"))
    with Master(undeclared) as master:
        assert master.warnings == [
            "controller (EmffController) inputs mu_dc[1,1]..[5,3] are not connected: they keep their start values",
            "plant (OrbitPlant) inputs mu_dc[1,2]..[5,3] are not connected: they keep their start values"]
    assert leftovers(private_tmp) == []             # closed without running: removed at once


def test_role_contracts_are_handed_in(ssp_dir, tmp_path, private_tmp):
    """The master knows no role: what a component requires comes from the contract handed in for
    it (here one for the plant); without one an unconnected input only warns."""
    hostile = rewrite(ssp_dir / "EmffProposed.ssp", tmp_path / "h.ssp", _unconnect("plant", "hdot_cmd[2,"))
    with pytest.raises(MasterError, match=r"plant \(OrbitPlant\) inputs hdot_cmd\[2,1\]\.\.\[2,3\] are not connected "
                                          r"\(required by the plant's contract\)$"):
        Master(hostile, contracts={"plant": Contract(required_inputs=("hdot_cmd",), reference="the plant's contract")})
    stateless = rewrite(ssp_dir / "EmffProposed.ssp", tmp_path / "s.ssp", _unconnect("controller", "r[2,"))
    with Master(stateless) as master:
        assert master.warnings == ["controller (EmffController) inputs r[2,1]..[2,3] are not connected: they keep "
                                   "their start values"]
    assert leftovers(private_tmp) == []


def test_a_shared_parameter_that_is_not_finite_is_refused_before_the_first_step(ssp_dir, tmp_path):
    """NaN set on one component (and so on every one that shares it) or bound in one SSV: the
    value is said to be not finite, before the first step."""
    with Master(ssp_dir / "EmffProposed.ssp") as master:
        with pytest.raises(MasterError, match=r"^parameter mass\[1\] is not finite: controller = nan, plant = nan$"):
            master.initialise(overrides={"plant": {"mass[1]": float("nan")}})
        assert all(not inst.initialised for inst in master.components.values())
    with zipfile.ZipFile(ssp_dir / "EmffProposed.ssp") as src:
        text = src.read(PLANT_SSV).decode()
    bound = re.sub(r'(<ssv:Parameter name="ac_frequency">\s*<ssv:Real value=")[^"]+', r"\1NaN", text)
    assert bound != text   # the allocator's stays finite
    with Master(rewrite(ssp_dir / "EmffProposed.ssp", tmp_path / "nan.ssp",
                        members={PLANT_SSV: bound.encode()})) as master:
        with pytest.raises(MasterError, match=r"^parameter ac_frequency is not finite: plant = nan$"):
            master.initialise()


def test_overrides_are_checked_like_bindings(ssp_dir, private_tmp):
    with Master(ssp_dir / "EmffProposed.ssp") as master:
        for values, pattern in (({"rw_count": 2.5}, r"plant\.rw_count = 2\.5 is not an Integer value"),
                                ({"r[1,1]": 1.0}, r"plant\.r\[1,1\] is an output of OrbitPlant, not a parameter"),
                                ({"mass[1]": "heavy"}, r"plant\.mass\[1\] = 'heavy' \(str\) is not a Real value"),
                                ({"gravity_gradient": 1}, r"plant\.gravity_gradient = 1 \(int\) is not a Boolean")):
            with pytest.raises(MasterError, match=f"^parameter override: {pattern}"):
                master.initialise(overrides={"plant": values})
        assert not any(inst.instantiated for inst in master.components.values())


def test_cli_subprocess_errors_have_no_traceback(ssp_dir, tmp_path):
    for case in ("absolute source", "binding to an output", "unit mismatch"):
        hostile = CASES[case][0](tmp_path, ssp_dir / "EmffProposed.ssp")
        done = _emff(["run", hostile, "--stop-time", "1", "-o", tmp_path / "out", "--quiet"], tmp_path)
        assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
        assert re.search(CASES[case][1], done.stderr.strip().splitlines()[-1]), done.stderr
        assert leftovers(tmp_path / "tmpdir") == []


def test_cli_run_ended_by_an_error_leaves_no_folder(ssp_dir, tmp_path):
    """The FMUs ran (their packages imported), then the run failed: removed at the process's exit."""
    done = _emff(["run", ssp_dir / "EmffProposed.ssp", "--stop-time", "1", "--set", "plant.mass[3]=-1",
                  "--set", "controller.mass[3]=-1", "-o", tmp_path / "out", "--quiet"], tmp_path)
    assert done.returncode == 1 and "mass[3] = -1.0 kg" in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert leftovers(tmp_path / "tmpdir") == []


def _emff(args, tmp: Path, **kwargs):
    (tmp / "tmpdir").mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(tmp / "tmpdir"), "PYTHONPATH": str(ROOT / "src")}
    return subprocess.run([sys.executable, "-m", "emff_system", *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=tmp, timeout=300, **kwargs)


DRIVER = """
import signal, sys
from cosim.algorithm.master import Master

stopped = []
signal.signal(signal.SIGTERM, lambda signum, frame: stopped.append(signum))   # acted on between steps
with Master(sys.argv[1]) as master:
    master.initialise()
    print("running", flush=True)
    for _ in range(int(sys.argv[2])):
        if stopped:
            sys.exit(128 + stopped[0])
        master.step(0.1)
"""


@pytest.mark.parametrize("steps, kill", [(10, False), (30000, True)])
def test_a_run_leaves_no_folder_after_exit(ssp_dir, tmp_path, steps, kill):
    """A process that ran a master (its FMUs' packages imported) removes the folder at exit, also
    when its SIGTERM handler ends the run between steps."""
    private = tmp_path / "tmpdir"
    private.mkdir()
    env = {**os.environ, "TMPDIR": str(private), "PYTHONPATH": str(ROOT / "src")}
    process = subprocess.Popen([sys.executable, "-c", DRIVER, str(ssp_dir / "EmffProposed.ssp"), str(steps)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert process.stdout.readline() == "running\n"
    if kill:
        time.sleep(1.0)
        assert leftovers(private)                 # in use while it runs
        process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == (143 if kill else 0), err
    assert leftovers(private) == []


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_cli_run_ended_by_a_signal_leaves_no_folder(ssp_dir, tmp_path, signum):
    private = tmp_path / "tmpdir"
    private.mkdir()
    env = {**os.environ, "TMPDIR": str(private), "PYTHONPATH": str(ROOT / "src")}
    process = subprocess.Popen([sys.executable, "-m", "emff_system", "run", str(ssp_dir / "EmffProposed.ssp"),
                                "--stop-time", "3000", "-o", str(tmp_path / "out"), "--no-plot"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    for line in process.stderr:                   # until it steps
        if "in steps of" in line:
            break
    time.sleep(1.5)
    assert leftovers(private)
    process.send_signal(signum)
    _, err = process.communicate(timeout=120)
    assert process.returncode > 0 and "Traceback" not in err, (process.returncode, err)
    assert leftovers(private) == []


def test_random_ssd_and_ssv_edits_load_or_give_one_line(ssp_dir, tmp_path, private_tmp):
    """Bounded fuzz: 40 random edits (an attribute set to junk, an element removed or doubled) of the
    SSD or a parameter set; each loads or gives one MasterError line, never another exception."""
    import copy
    import random

    rng = random.Random(20261216)
    junk = ["", "abc", "-1", "0", "NaN", "inf", "../x", "/etc/passwd", "resources/DipoleAllocator.fmu",
            "controller", "plant", "r[1,1]", "1e400", "2.5", "true"]
    base = ssp_dir / "EmffProposed.ssp"
    with zipfile.ZipFile(base) as src:
        originals = {SSD: src.read(SSD), PLANT_SSV: src.read(PLANT_SSV)}
    outcomes = {"loaded": 0, "refused": 0}
    for k in range(40):
        member = rng.choice([SSD, SSD, PLANT_SSV])
        root = ET.fromstring(originals[member])
        parents = {child: parent for parent in root.iter() for child in parent}
        for _ in range(rng.randint(1, 3)):
            element = rng.choice(list(parents))
            choice = rng.random()
            if choice < 0.5 and element.attrib:
                element.set(rng.choice(list(element.attrib)), rng.choice(junk))
            elif choice < 0.75:
                if element in list(parents[element]):   # not removed already
                    parents[element].remove(element)
            else:
                parents[element].append(copy.deepcopy(element))
        hostile = rewrite(base, tmp_path / f"fuzz{k}.ssp", members={member: ET.tostring(root)})
        try:
            Master(hostile, log_level=5).close()
            outcomes["loaded"] += 1
        except MasterError as exc:
            assert "\n" not in str(exc), str(exc)
            outcomes["refused"] += 1
    assert outcomes["refused"] >= 20, outcomes
    assert leftovers(private_tmp) == []
