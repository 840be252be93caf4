"""The shipped EDS: generated from object_dictionary.def, loaded by `canopen`, true to the firmware.

The last test drives the firmware (lockstep virtual board) with canopen's own SDO client and
reads every object the EDS lists, checking size, access and constant values against the EDS.
"""

from __future__ import annotations

import canopen
import pytest
from canopen.objectdictionary import ODVariable, datatypes

from host import cli
from host.canopen.eds import eds_path, eds_text
from host.tools import gen_eds


def _variables(od: canopen.ObjectDictionary) -> list[ODVariable]:
    out = []
    for obj in od.values():
        out.extend([obj] if isinstance(obj, ODVariable) else obj.values())
    return out


def test_checked_in_eds_is_generated_from_the_def():
    assert eds_text() == gen_eds.generate()
    assert gen_eds.main(["--check"]) == 0


@pytest.mark.parametrize("node_id", [1, 2, 3])
def test_canopen_loads_the_eds_per_node(node_id):
    od = canopen.import_od(str(eds_path()), node_id)
    assert od[0x1000].default == 0x00020192  # CiA 402 servo drive
    assert od[0x6502].default & 0x85 == 0x85  # PP, PV, CSP
    assert od[0x1014].default == 0x80 + node_id
    # CiA 402's predefined PDO set on the predefined connection set's COB-IDs
    assert [od[0x1400 + k][1].default for k in range(4)] == [
        base + node_id for base in (0x200, 0x300, 0x400, 0x500)]
    assert [od[0x1800 + k][1].default for k in range(3)] == [
        0x40000000 + base + node_id for base in (0x180, 0x280, 0x380)]  # valid, no RTR
    assert od[0x1803][1].default & 0x80000000  # TPDO4 (velocity) not valid by default
    assert od[0x1404][1].default & od[0x1804][1].default & 0x80000000  # the torque PDOs
    assert od[0x1010][1].access_type == od[0x1011][1].access_type == "rw"
    assert od[0x1018][4].default == node_id  # serial number
    assert od[0x1008].default == "hilbridge axis"
    assert od[0x6040].access_type == "rw" and od[0x6041].access_type == "ro"
    assert od[0x607D][1].data_type == datatypes.INTEGER32


def test_default_pdo_mappings_name_mappable_objects_of_the_right_width():
    """CiA 402's predefined mappings, PDO 5 the torque pair; every entry writable (dynamic
    mapping: canopen's pdo.save() writes only the entries the EDS says are writable)."""
    od = canopen.import_od(str(eds_path()), 1)
    expected = {
        0x1600: [(0x6040, 0)],
        0x1601: [(0x6040, 0), (0x6060, 0)],
        0x1602: [(0x6040, 0), (0x607A, 0)],
        0x1603: [(0x6040, 0), (0x60FF, 0)],
        0x1604: [(0x6040, 0), (0x6071, 0)],
        0x1A00: [(0x6041, 0)],
        0x1A01: [(0x6041, 0), (0x6061, 0)],
        0x1A02: [(0x6041, 0), (0x6064, 0)],
        0x1A03: [(0x6041, 0), (0x606C, 0)],
        0x1A04: [(0x6041, 0), (0x6077, 0)],
    }
    for map_index in expected:
        assert all(od[map_index][sub].access_type == "rw" for sub in range(9))
    for map_index, objects in expected.items():
        n = od[map_index][0].default
        got = []
        for sub in range(1, n + 1):
            entry = od[map_index][sub].default
            index, subindex, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
            var = (
                od[index]
                if subindex == 0 and isinstance(od[index], ODVariable)
                else (od[index][subindex])
            )
            assert var.pdo_mappable, hex(index)
            assert len(var.encode_raw(0)) * 8 == bits
            got.append((index, subindex))
        assert got == objects


def test_limits_and_control_table_items_follow_control_table_def():
    od = canopen.import_od(str(eds_path()), 1)
    from host import control_table as ct

    assert od[0x6081].max == ct.PROFILE_VELOCITY.max
    assert od[0x6083].max == ct.PROFILE_ACCELERATION.max
    assert od[0x607D][1].default == ct.MIN_POSITION_LIMIT.default
    assert od[0x607D][2].default == ct.MAX_POSITION_LIMIT.default
    assert od[0x6064].access_type == "ro"  # Present Position is read-only
    assert od[0x1017].default == 100


def test_generator_rejects_inconsistent_definitions():
    ct_text = gen_eds.CT_DEF_PATH.read_text()
    wrong_width = 'OD_CT(0x6064, 0, X, I16, 0, PRESENT_POSITION, "x")\n'
    with pytest.raises(ValueError, match="width/sign"):
        gen_eds.parse_od(wrong_width, ct_text)
    twice = (
        'OD_RECORD(0x2000, R, "r")\n'
        'OD_ENTRY(0x2000, 0, A, U8, RO, CONST, 0, 1, 0, 255, "a")\n'
        'OD_ENTRY(0x2000, 0, B, U8, RO, CONST, 0, 1, 0, 255, "b")\n'
    )
    with pytest.raises(ValueError, match="defined twice"):
        gen_eds.parse_od(twice, ct_text)
    with pytest.raises(ValueError, match="unknown flags"):
        gen_eds.parse_od('OD_ENTRY(0x2001, 0, C, U8, RO, CONST, CO_PDQ, 1, 0, 255, "c")\n', ct_text)


def test_cli_eds_writes_the_shipped_file(tmp_path, capsys):
    out = tmp_path / "axis.eds"
    assert cli.main(["eds", "--out", str(out)]) == 0
    assert out.read_text() == eds_text()
    assert cli.main(["eds"]) == 0
    assert capsys.readouterr().out == eds_text()
    assert cli.main(["eds", "--out", str(tmp_path / "missing" / "x.eds")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("hilbridge eds: error: cannot write") and err.count("\n") == 1


class _LockstepNetwork:
    """The part of canopen.Network an SdoClient uses, on the lockstep board: a request goes into
    the firmware and the board is stepped until the node answers (virtual time, no threads)."""

    def __init__(self, board, node_id: int) -> None:
        self.board = board
        self.node_id = node_id
        self.sdo: canopen.sdo.SdoClient | None = None

    def send_message(self, can_id: int, data, remote: bool = False) -> None:
        self.board.can_write(can_id, bytes(data))
        for _ in range(100):
            self.board.run_steps(1)
            for cob_id, payload in self.board.can_read():
                if cob_id == 0x580 + self.node_id:
                    self.sdo.on_response(cob_id, payload, self.board.time_s)
            if not self.sdo.responses.empty():
                return


def _sdo_client(board, node_id: int) -> canopen.sdo.SdoClient:
    od = canopen.import_od(str(eds_path()), node_id)
    sdo = canopen.sdo.SdoClient(0x600 + node_id, 0x580 + node_id, od)
    network = _LockstepNetwork(board, node_id)
    network.sdo = sdo
    sdo.network = network
    return sdo


def _mapping_of_a_valid_pdo(sdo, var) -> bool:
    """A mapping object CiA 301 keeps: any of a valid PDO's, an entry while sub 0 is not 0."""
    if not (0x1600 <= var.index <= 0x17FF or 0x1A00 <= var.index <= 0x1BFF):
        return False
    valid = not sdo.upload(var.index - 0x200, 1)[3] & 0x80  # 0x16xx -> 0x14xx, 0x1Axx -> 0x18xx
    return valid or (var.subindex > 0 and sdo.upload(var.index, 0)[0] != 0)


@pytest.mark.parametrize("node_id", [1, 3])
def test_every_eds_object_answers_on_the_firmware(board, node_id):
    sdo = _sdo_client(board, node_id)
    for var in _variables(sdo.od):
        name = f"0x{var.index:04X}sub{var.subindex} {var.name}"
        data = sdo.upload(var.index, var.subindex)
        if var.data_type == datatypes.VISIBLE_STRING:
            assert data.decode() == var.default, name
        else:
            assert len(data) == len(var.encode_raw(0)), name
        if var.access_type == "const":
            assert var.decode_raw(data) == var.default, name
        if var.index in (0x1010, 0x1011) and var.subindex:
            with pytest.raises(canopen.SdoAbortedError) as err:  # not the signature
                sdo.download(var.index, var.subindex, data)
            assert err.value.code == 0x08000020, name
        elif var.access_type == "rw" and _mapping_of_a_valid_pdo(sdo, var):
            with pytest.raises(canopen.SdoAbortedError) as err:  # CiA 301: disable it first
                sdo.download(var.index, var.subindex, data)
            assert err.value.code == 0x08000022, name
        elif var.access_type == "rw":
            sdo.download(var.index, var.subindex, data)  # the value it holds is accepted
        else:
            with pytest.raises(canopen.SdoAbortedError) as err:
                sdo.download(var.index, var.subindex, data)
            assert err.value.code == 0x06010002, name
    for index, sub, code in ((0x2000, 0, 0x06020000), (0x1018, 5, 0x06090011)):
        with pytest.raises(canopen.SdoAbortedError) as err:
            sdo.upload(index, sub)
        assert err.value.code == code
