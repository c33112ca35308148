"""RTDE packages against bytes written out by hand from UR's RTDE guide (protocol 2)."""

import struct

import pytest

from forehand.hrc.arm import rtde_protocol as rtde
from forehand.hrc.arm.rtde_protocol import PackageType, Recipe, TextMessage


def test_package_types_are_the_guides_letters():
    """Each package type is the ASCII code of its letter in the guide."""
    assert [chr(t) for t in PackageType] == ["V", "v", "M", "U", "O", "I", "S", "P"]
    assert PackageType.REQUEST_PROTOCOL_VERSION == 86 and PackageType.DATA_PACKAGE == 85


def test_protocol_version_request_bytes():
    """A 'V' request for protocol 2: size 5, 'V', uint16 2, big-endian."""
    assert rtde.encode_protocol_version_request(2) == b"\x00\x05V\x00\x02"
    assert rtde.decode_protocol_version_request(b"\x00\x02") == 2


def test_empty_requests_are_a_bare_header():
    """'v', 'S' and 'P' requests carry no payload: 3 bytes each."""
    assert rtde.encode_package(PackageType.GET_URCONTROL_VERSION) == b"\x00\x03v"
    assert rtde.encode_package(PackageType.CONTROL_PACKAGE_START) == b"\x00\x03S"
    assert rtde.encode_package(PackageType.CONTROL_PACKAGE_PAUSE) == b"\x00\x03P"


def test_accepted_replies():
    """'V' / 'S' / 'P' replies are one uint8: 1 accepted, 0 refused."""
    assert rtde.encode_accepted(PackageType.CONTROL_PACKAGE_START, True) == b"\x00\x04S\x01"
    assert rtde.encode_accepted(PackageType.REQUEST_PROTOCOL_VERSION, False) == b"\x00\x04V\x00"
    assert rtde.decode_accepted(b"\x01") is True and rtde.decode_accepted(b"\x00") is False


def test_controller_version_reply_bytes():
    """The 'v' reply is four big-endian uint32: major, minor, bugfix, build."""
    package = rtde.encode_controller_version(5, 15, 2, 107)
    assert package == (
        b"\x00\x13v" b"\x00\x00\x00\x05" b"\x00\x00\x00\x0f" b"\x00\x00\x00\x02" b"\x00\x00\x00\x6b"
    )
    assert rtde.decode_controller_version(package[3:]) == (5, 15, 2, 107)


def test_setup_outputs_request_bytes():
    """'O': a big-endian double frequency (125 Hz = 0x405F4000...) then the names by commas."""
    package = rtde.encode_setup_outputs(125.0, ["actual_q", "robot_mode"])
    assert package == b"\x00\x1eO" b"\x40\x5f\x40\x00\x00\x00\x00\x00" b"actual_q,robot_mode"
    kind, payload = package[2], package[3:]
    assert rtde.decode_setup_request(kind, payload) == (125.0, ["actual_q", "robot_mode"])


def test_trailing_comma_is_a_trailing_empty_name():
    """ur_rtde ends its list with a comma: decoding keeps the empty name for the server to drop."""
    payload = struct.pack(">d", 500.0) + b"timestamp,actual_q,"
    frequency, names = rtde.decode_setup_request(PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS, payload)
    assert frequency == 500.0 and names == ["timestamp", "actual_q", ""]


def test_setup_inputs_and_reply_bytes():
    """'I' carries only names; a setup reply is the uint8 recipe id then the types by commas."""
    assert rtde.encode_setup_inputs(["speed_slider_mask", "speed_slider_fraction"]) == (
        b"\x00\x2aIspeed_slider_mask,speed_slider_fraction"
    )
    reply = rtde.encode_setup_reply(
        PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS, 1, ["VECTOR6D", "INT32"]
    )
    assert reply == b"\x00\x12O\x01VECTOR6D,INT32"
    assert rtde.decode_setup_reply(reply[3:]) == (1, ["VECTOR6D", "INT32"])
    assert rtde.decode_setup_reply(b"\x00NOT_FOUND,DOUBLE") == (0, ["NOT_FOUND", "DOUBLE"])


def test_data_package_bytes():
    """A 'U' package: the recipe id, then each field big-endian in recipe order."""
    recipe = Recipe(
        1, ("robot_mode", "speed_scaling", "safety_status_bits"), ("INT32", "DOUBLE", "UINT32")
    )
    package = recipe.pack({"robot_mode": 7, "speed_scaling": 0.5, "safety_status_bits": 4})
    assert package == (
        b"\x00\x14U\x01" b"\x00\x00\x00\x07" b"\x3f\xe0\x00\x00\x00\x00\x00\x00" b"\x00\x00\x00\x04"
    )
    assert recipe.unpack(package[3:]) == {
        "robot_mode": 7,
        "speed_scaling": 0.5,
        "safety_status_bits": 4,
    }


def test_vector_fields_round_trip():
    """VECTOR6D / VECTOR3D / VECTOR6INT32 / UINT64 / BOOL / UINT8 fields pack and unpack exactly."""
    names = ("actual_q", "actual_tool_accelerometer", "joint_mode", "actual_digital_input_bits",
             "output_bit_register_64", "tool_output_mode")  # fmt: skip
    recipe = Recipe(3, names, tuple(rtde.OUTPUT_TYPES[n] for n in names))
    values = {
        "actual_q": [0.1, -2.6, 2.6, -1.5707963267948966, 1e-300, -0.0],
        "actual_tool_accelerometer": [0.0, 0.0, 9.81],
        "joint_mode": [253, 253, -1, 0, 2**31 - 1, -(2**31)],
        "actual_digital_input_bits": 2**64 - 1,
        "output_bit_register_64": True,
        "tool_output_mode": 255,
    }
    package = recipe.pack(values)
    assert len(package) == 3 + 1 + 48 + 24 + 24 + 8 + 1 + 1
    assert recipe.unpack(package[3:]) == values


def test_text_message_bytes():
    """'M' (protocol 2): length + message, length + source, uint8 level."""
    package = rtde.encode_text_message(TextMessage("hi", "me", TextMessage.WARNING))
    assert package == b"\x00\x0aM\x02hi\x02me\x02"
    assert rtde.decode_text_message(package[3:]) == TextMessage("hi", "me", 2)


def test_split_packages_keeps_an_incomplete_tail():
    """A byte stream splits into whole packages; a partial package is kept for the next read."""
    stream = rtde.encode_protocol_version_request(2) + b"\x00\x04S\x01" + b"\x00\x13v\x00\x00"
    packages, rest = rtde.split_packages(stream)
    assert packages == [(ord("V"), b"\x00\x02"), (ord("S"), b"\x01")]
    assert rest == b"\x00\x13v\x00\x00"


def test_zero_values_have_the_types_shape():
    """Zeros: False for BOOL, 0 for integers, 0.0 for doubles, lists for vectors."""
    assert rtde.zero_value("BOOL") is False and rtde.zero_value("UINT64") == 0
    assert rtde.zero_value("DOUBLE") == 0.0 and isinstance(rtde.zero_value("DOUBLE"), float)
    assert rtde.zero_value("VECTOR3D") == [0.0] * 3 and rtde.zero_value("VECTOR6INT32") == [0] * 6
    with pytest.raises(rtde.ProtocolError, match="unknown RTDE data type 'NOT_FOUND'"):
        rtde.zero_value("NOT_FOUND")


def test_output_table_has_every_type_known():
    """Every output and input in the tables has a type the codec can pack."""
    assert set(rtde.OUTPUT_TYPES.values()) <= set(rtde.TYPE_FORMATS)
    assert set(rtde.INPUT_TYPES.values()) <= set(rtde.TYPE_FORMATS)
    assert rtde.OUTPUT_TYPES["output_int_register_47"] == "INT32"
    assert rtde.INPUT_TYPES["speed_slider_mask"] == "UINT32"


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: rtde.decode_header(b"\x00\x02V"), "smaller than its 3-byte header"),
        (lambda: rtde.decode_controller_version(b"\x00" * 15), "expected 16 bytes, got 15"),
        (lambda: Recipe(1, ("a", "b"), ("DOUBLE",)), "2 names but 1 types"),
        (lambda: Recipe(1, ("a",), ("NOT_FOUND",)), "unknown or unavailable types"),
        (
            lambda: Recipe(1, ("q",), ("VECTOR6D",)).pack({"q": [0.0] * 5}),
            "q is VECTOR6D: 6 values",
        ),
        (lambda: Recipe(1, ("m",), ("INT32",)).unpack(b"\x02\x00\x00\x00\x07"), "for recipe 2"),
        (lambda: rtde.encode_package(85, b"\x00" * 70000), "exceeds the uint16 size"),
        (lambda: rtde.decode_text_message(b"\x05hi"), "truncated RTDE text message"),
    ],
)
def test_malformed_input_is_a_clear_protocol_error(call, message):
    """Bad bytes or recipes raise ProtocolError saying what is wrong."""
    with pytest.raises(rtde.ProtocolError, match=message):
        call()
