"""The wire contract has one description (firmware/dialect/scout.xml + contract.toml) and no hand
copy: the generated C enums equal mavgen's reading of the same XML (pymavlink, an independent
parser), the protocol's parameter tables are the generated ones, and no hand-written source
defines a contract value itself."""
import ast
import re
from pathlib import Path

import pytest

from scout_codegen.contract import ContractError, contract, load
from scout_codegen.emit_contract import contract_header, markdown_tables
from scout_model.model import load_robot

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def robot():
    return load_robot("scout3")


@pytest.fixture(scope="module")
def header(robot):
    return contract_header(robot, "0" * 16)


def test_c_enums_are_mavgens(header):
    from scout_host.link import dialect
    m = dialect.load()
    got = {n: int(v) for n, v in re.findall(r"^   (SCOUT_\w+)=(\d+),$", header, re.M)}
    want = {e.name: v for name, entries in m.enums.items() if name.startswith("SCOUT_")
            for v, e in entries.items()}
    assert got == want and len(want) > 60


def test_the_protocols_tables_are_generated(robot):
    text = (REPO / "firmware" / "PROTOCOL.md").read_text()
    a = text.index("<!-- generated: scout-codegen params-table")
    b = text.index("<!-- end of generated tables -->")
    assert text[text.index("\n", a) + 1:b] == markdown_tables(robot), \
        "firmware/PROTOCOL.md: regenerate with `python -m scout_codegen.cli params-table`"


def test_host_units_are_the_contracts():
    from scout_host.link import contract as hc
    c = contract()
    assert hc.Q_UNIT * c.units["q_per_rad"] == pytest.approx(1.0)
    assert hc.CHANNELS == tuple(c.channels) and len(hc.CHANNELS) == 6
    assert c.param_count == 70


def _sources(*globs):
    for g in globs:
        yield from sorted(REPO.glob(g))


def test_no_hand_copy_in_c():
    """No hand-written C defines an enum entry, a unit or a parameter index of the contract
    (#define NAME or NAME = in an enum), nor spells out the channel names."""
    c = contract()
    names = {n for entries in c.enums.values() for n, _ in entries}
    names |= {f"SCOUT_UNITS_{k.upper()}" for k in c.units} | {p.c_index for p in c.params}
    names |= {"P_GENERAL_COUNT", "PARAM_CH_FIELDS", "P_COUNT", "SCOUT_CH", "SCOUT_JOINTS"}
    define = re.compile(r"#\s*define\s+(\w+)|\b(\w+)\s*=\s*-?\d")
    bad = []
    for f in _sources("firmware/src/**/*.[ch]", "firmware/fuzz/*.c", "firmware/bench/*.c"):
        text = f.read_text()
        for m in define.finditer(text):
            n = m.group(1) or m.group(2)
            if n in names:
                bad.append(f"{f.relative_to(REPO)}: {n}")
        if re.search(r'"L1",\s*"L2"', text):
            bad.append(f"{f.relative_to(REPO)}: the channel names")
    assert bad == []


def _constants(tree):
    """(name, value) of every NAME = int, A, B = int, int, and {"NAME": int} / {int: "NAME"}."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name) and isinstance(node.value, ast.Constant):
                    yield t.id, node.value.value
                elif isinstance(t, ast.Tuple) and isinstance(node.value, ast.Tuple):
                    yield from ((a.id, b.value) for a, b in zip(t.elts, node.value.elts)
                                if isinstance(a, ast.Name) and isinstance(b, ast.Constant))
        elif isinstance(node, ast.Dict):
            for k, v in zip(node.keys, node.values):
                if isinstance(k, ast.Constant) and isinstance(v, ast.Constant):
                    yield (k.value, v.value) if isinstance(k.value, str) else (v.value, k.value)


def hand_copies(source: str, entries) -> list[str]:
    """Constants whose name is an enum entry's (or its tail, e.g. STATE_DONE, FL_OVERRUN, DONE)
    with that entry's value: a copy of the dialect written by hand."""
    out = []
    for name, v in _constants(ast.parse(source)):
        if not (isinstance(name, str) and name.replace("_", "").isupper()
                and isinstance(v, int) and not isinstance(v, bool)):
            continue
        tail = name.split("_", 1)[1] if "_" in name else name
        for e, ev in entries:
            if ev == v and (e == name or e.endswith("_" + name)
                            or (len(tail) >= 4 and e.endswith("_" + tail))):
                out.append(f"{name} = {v} ({e})")
                break
    return out


def test_the_copy_finder_finds_copies():
    entries = [n_v for es in contract().enums.values() for n_v in es]
    src = ("RUNNING, HOLD = 3, 4\nFL_OVERRUN = 0x0040\nCMD = {'START': 1}\n"
           "SETTLE_S = 3\nERR_FAR = 9\n")
    assert hand_copies(src, entries) == ["RUNNING = 3 (SCOUT_STATE_RUNNING)",
                                         "HOLD = 4 (SCOUT_STATE_HOLD)",
                                         "FL_OVERRUN = 64 (SCOUT_FLAG_OVERRUN)",
                                         "START = 1 (SCOUT_CMD_START)"]


def test_no_hand_copy_in_python():
    """No host, simulator or codegen module writes a dialect enum value itself, nor lists the
    channel names."""
    entries = [n_v for es in contract().enums.values() for n_v in es]
    bad = []
    for f in _sources("host/scout_host/**/*.py", "hil_sim/scout_hil/**/*.py",
                      "codegen/scout_codegen/**/*.py"):
        rel = str(f.relative_to(REPO))
        text = f.read_text()
        bad += [f"{rel}: {c}" for c in hand_copies(text, entries)]
        if re.search(r"""\(\s*["']L1["'],\s*["']L2["']""", text):
            bad.append(f"{rel}: the channel names")
    assert bad == []


def test_a_broken_description_is_named(tmp_path):
    xml = REPO / "firmware" / "dialect" / "scout.xml"
    good = (REPO / "firmware" / "dialect" / "contract.toml").read_text()
    bad = tmp_path / "contract.toml"
    bad.write_text(good.replace("default = 500\nmin = 100", "default = 50\nmin = 100"))
    with pytest.raises(ContractError, match=r"contract.toml: param 3 \(HB_TIMEOUT_MS\): default 50 "
                                            r"outside 100\.\.60000"):
        load(xml, bad)
    bad.write_text(good.replace('type = "float"\ndefault = 0.35', 'type = "real"\ndefault = 0.35'))
    with pytest.raises(ContractError, match=r"param 9 \(START_TOL_RAD\): type 'real'"):
        load(xml, bad)
