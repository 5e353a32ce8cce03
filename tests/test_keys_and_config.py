import pytest

from bus import keys
from bus.session import DEFAULT_ROUTER, BusConfig


def test_default_namespace():
    assert keys.sim("r1", "obs") == "tt/sim/r1/obs"
    assert keys.alive("sim", "r1") == "tt/alive/sim/r1"
    assert keys.profiles("sam", "get") == "tt/profiles/sam/get"
    assert keys.assistant("sam", "events") == "tt/assistant/sam/events"
    assert keys.model("step") == "tt/model/step"
    assert keys.sim_camera("r1", "top") == "tt/sim/r1/camera/top"


def test_namespace_override(monkeypatch):
    monkeypatch.setenv(keys.NAMESPACE_ENV, "lab2")
    assert keys.model("plan") == "lab2/model/plan"
    assert keys.parse_alive("lab2/alive/model/x") == ("model", "x")


@pytest.mark.parametrize("bad", ["a/b", "*", "**", "with space", ""])
def test_key_chunks_cannot_change_the_key_shape(bad):
    with pytest.raises(ValueError, match="bad user"):
        keys.profiles(bad, "get")


def test_unknown_leaf_is_named():
    with pytest.raises(ValueError, match="unknown sim key 'teleport'"):
        keys.sim("r1", "teleport")


def test_parse_alive_refuses_other_keys():
    with pytest.raises(ValueError, match="not a liveliness key"):
        keys.parse_alive("tt/sim/r1/obs")


def test_config_from_env(monkeypatch):
    monkeypatch.delenv("TABLETALK_ROUTER", raising=False)
    assert BusConfig.from_env().router == DEFAULT_ROUTER
    monkeypatch.setenv("TABLETALK_ROUTER", "tcp/127.0.0.1:9999")
    assert BusConfig.from_env().router == "tcp/127.0.0.1:9999"
    assert BusConfig.from_env(router="tcp/10.0.0.1:1").router == "tcp/10.0.0.1:1"


@pytest.mark.parametrize("bad", ["127.0.0.1:7447", "tcp/localhost", "http/x:1", "tcp/:80"])
def test_bad_endpoint_is_named(bad):
    with pytest.raises(ValueError, match="bad Zenoh endpoint"):
        BusConfig(router=bad)


def test_bad_mode_is_named():
    with pytest.raises(ValueError, match="bad bus mode 'server'"):
        BusConfig(mode="server")  # type: ignore[arg-type]


def test_router_config_listens_where_clients_connect():
    config = BusConfig(router="tcp/127.0.0.1:7000").for_router()
    assert config.mode == "router" and config.listen == ("tcp/127.0.0.1:7000",)
