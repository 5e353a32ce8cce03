import pytest

from bus.messages import Ping, ServiceInfo
from bus.profile_messages import Operation
from bus.schema import MAX_REQUEST_BYTES, DecodeFailure, decode, decode_request, encode
from bus.sim_messages import Scene, SkillRequest


def test_round_trip_keeps_every_field():
    info = ServiceInfo(
        role="sim", id="a", version="1", pid=3, started_at=1.5, seq=7, details={"k": "v"}
    )
    assert decode(encode(info), ServiceInfo, ServiceInfo.encoding()) == info


def test_encoding_names_schema_and_version():
    assert Ping.encoding() == "application/json;tt.Ping/1"


def test_wrong_type_names_field_and_value():
    with pytest.raises(DecodeFailure) as caught:
        decode(b'{"seq": "seven"}', Ping)
    assert caught.value.field == "$.seq"
    assert caught.value.value == "seven"
    assert "Expected `int`, got `str`" in str(caught.value)
    assert "tt.Ping" in str(caught.value)


def test_nested_field_path_and_value():
    payload = b'{"objects": [{"kind": "block"}, {"kind": "block", "position": [0.1, "left"]}]}'
    with pytest.raises(DecodeFailure) as caught:
        decode(payload, Scene)
    assert caught.value.field == "$.objects[1].position[1]"
    assert caught.value.value == "left"


def test_bad_dict_value_shows_the_dict():
    payload = (
        b'{"role":"r","id":"i","version":"v","pid":1,"started_at":0,"seq":1,"details":{"a":3}}'
    )
    with pytest.raises(DecodeFailure) as caught:
        decode(payload, ServiceInfo)
    assert caught.value.field == "$.details[...]"
    assert caught.value.value == {"a": 3}


def test_missing_field_is_named():
    with pytest.raises(DecodeFailure) as caught:
        decode(b"{}", SkillRequest)
    assert caught.value.field == "$.text"
    assert "missing required field" in str(caught.value)


def test_unknown_field_is_refused():
    with pytest.raises(DecodeFailure) as caught:
        decode(b'{"seq": 1, "sneaky": true}', Ping)
    assert "sneaky" in str(caught.value)


def test_not_json():
    with pytest.raises(DecodeFailure) as caught:
        decode(b"\xff\x00garbage", Ping)
    assert caught.value.field == "$"
    assert "not valid JSON" in str(caught.value)


def test_wrong_schema_in_encoding_is_refused():
    with pytest.raises(DecodeFailure) as caught:
        decode(encode(Ping(seq=1)), SkillRequest, Ping.encoding())
    assert "expected schema tt.SkillRequest/1, got tt.Ping/1" in str(caught.value)


def test_bare_encoding_is_accepted():
    assert decode(b'{"seq": 2}', Ping, "application/json").seq == 2


def test_what_a_service_receives_is_bounded_before_it_is_read():
    """An empty payload is not a default request, an oversized one is not read, and nesting
    the decoder cannot follow is a DecodeFailure, not a RecursionError."""
    with pytest.raises(DecodeFailure, match=r"empty payload: send a tt\.Ping JSON object"):
        decode_request(b"", Ping)
    with pytest.raises(DecodeFailure, match=f"at most {MAX_REQUEST_BYTES} are read"):
        decode_request(b'{"seq": 1}' + b" " * MAX_REQUEST_BYTES, Ping)
    deep = b"[" * 30_000 + b"]" * 30_000
    with pytest.raises(DecodeFailure, match=r"Expected `object`, got `array` \(field \$"):
        decode_request(deep, Ping)  # was a RecursionError while explaining the failure
    assert decode_request(b'{"seq": 1}', Ping) == Ping(seq=1)


def test_a_preference_is_refused_with_a_confidence_outside_0_1_or_an_oversized_part():
    """Issue 15's probe stored confidence -5 and 1 MB keys and values (an import skipped the
    limits the service applies to what it extracts)."""
    value = '{"kind": "free_text", "text": "%s"}'
    op = '{"op": "add", "kind": "free_text", "key": "%s", "value": %s, "confidence": %s}'
    with pytest.raises(DecodeFailure, match=r"Expected `float` >= 0.0 \(field \$.confidence"):
        decode((op % ("k", value % "hi", "-5")).encode(), Operation)
    with pytest.raises(DecodeFailure, match=r"length <= 256 \(field \$.key"):
        decode((op % ("k" * 300, value % "hi", "1")).encode(), Operation)
    with pytest.raises(DecodeFailure, match=r"bad free_text value: \d+ bytes of JSON, at most"):
        decode((op % ("k", value % ("x" * 20_000), "1")).encode(), Operation)
    assert decode((op % ("k", value % "hi", "0.5")).encode(), Operation).confidence == 0.5
