import pytest

from bus import credentials, keys
from bus.access import SITE, access_control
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


def test_a_router_links_to_other_sites_only_over_tls_and_with_the_deployments_rules(tmp_path):
    with pytest.raises(ValueError, match="only a router connects"):
        BusConfig(connect=("tls/10.0.0.1:7447",))
    secured = BusConfig(router="tls/127.0.0.1:7000")
    with pytest.raises(ValueError, match="need the deployment's credentials"):
        secured.for_router(peers=("site-a",))
    credentials.ensure(tmp_path, "tls/127.0.0.1:7000")
    plain = BusConfig(router="tcp/127.0.0.1:7000", auth=str(tmp_path))
    with pytest.raises(ValueError, match="known by their TLS certificates"):
        plain.for_router(connect=("tcp/10.0.0.1:7447",), peers=("site-a",))
    deployment = BusConfig(router="tls/127.0.0.1:7000", auth=str(tmp_path))
    linked = deployment.for_router(connect=("tls/10.0.0.1:7447",), peers=("site-a",))
    assert linked.connect == ("tls/10.0.0.1:7447",) and linked.peers == ("site-a",)
    # it joins the other site's router as the deployment's router identity
    assert linked.user == credentials.ROUTER
    assert linked.password == credentials.load(tmp_path).password(credentials.ROUTER)


def test_between_sites_only_the_robots_keys_are_allowed():
    deployment = credentials.Deployment(router="tls/127.0.0.1:7000", roles={"sim": "x"},
                                        people={"ada": "y"})  # fmt: skip
    assert not [s for s in access_control(deployment)["subjects"] if s["id"] == SITE]
    rules = access_control(deployment, ("site-a", "site-b"))
    (subject,) = [s for s in rules["subjects"] if s["id"] == SITE]
    assert subject == {"id": SITE, "cert_common_names": ["site-a", "site-b"]}
    (policy,) = [p for p in rules["policies"] if p["id"] == SITE]
    crossing = [r for r in rules["rules"] if r["id"] in policy["rules"]]
    assert crossing and all(r["flows"] == ["ingress"] for r in crossing)
    roots = {k.split("/")[1] for r in crossing for k in r["key_exprs"]}
    assert roots == {"sim", "model", "info", "alive"}, roots  # no assistant, profiles, **
    served = {k for r in crossing if "reply" in r["messages"] for k in r["key_exprs"]}
    assert not [k for k in served if "profiles" in k or "assistant" in k], served
