"""Config: presets, layering, validation messages, the resolved config."""

from __future__ import annotations

import pytest

from squidflow.config import ConfigError, load_config, parse_override


def test_presets_load_and_differ():
    paper = load_config("paper")
    pub = load_config("published-code")
    assert paper["discretisation.rho"] == 30.0
    assert pub["discretisation.rho"] == 10.0
    assert pub["breathing.convention"] == "rad_per_s"
    assert pub["geometry.narrow_length"] == 200.0
    assert pub["cilia.slip_offset"] == 1
    # inherited unchanged
    assert pub["geometry.pair_centre"] == paper["geometry.pair_centre"]
    assert paper.geometry_hash() != pub.geometry_hash()


def test_unknown_preset():
    with pytest.raises(ConfigError, match=r"unknown preset 'nope'; allowed: paper, published-code, motile"):
        load_config("nope")


@pytest.mark.parametrize(
    "override, pattern",
    [
        ("discretisation.rho=0", r"'discretisation.rho': bad value 0; allowed: a number >= 1"),
        ("discretisation.rho=abc", r"'discretisation.rho': bad value 'abc'"),
        ("discretisation.blob=gauss", r"'discretisation.blob'.*allowed: one of 'cortez2001', 'cortez-common'"),
        ("discretisation.free=1", r"'discretisation.free'.*true or false"),
        ("geometry.transition_end=[1,2,3]", r"'geometry.transition_end'.*pair"),
        ("geometry.nope=1", r"unknown config key 'geometry.nope'; allowed in \[geometry\]"),
        ("nosection.key=1", r"unknown config section 'nosection'"),
        ("rho=3", r"expected 'section.key'"),
        ("cilia.slip_offset=0.5", r"'cilia.slip_offset'.*an integer"),
        ("nominal.omega=-1", r"'nominal.omega'.*> 0"),
    ],
)
def test_bad_overrides_name_key_value_and_allowed(override, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_config("paper", overrides=[override])


def test_override_parsing():
    assert parse_override("discretisation.rho=20") == ("discretisation.rho", 20)
    assert parse_override("discretisation.blob=cortez-common") == ("discretisation.blob", "cortez-common")
    assert parse_override("geometry.pair_centre=[1, 2]") == ("geometry.pair_centre", [1, 2])
    cfg = load_config("paper", overrides=["discretisation.rho=20", "discretisation.blob=cortez-common"])
    assert cfg["discretisation.rho"] == 20.0 and cfg["discretisation.blob"] == "cortez-common"


def test_config_file_layer_and_unknown_key(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('inherits = "published-code"\n[discretisation]\nrho = 12\n')
    cfg = load_config("paper", f)
    assert cfg.preset == "published-code"
    assert cfg["discretisation.rho"] == 12.0
    assert cfg["breathing.convention"] == "rad_per_s"
    f.write_text("[discretisation]\nrhoo = 12\n")
    with pytest.raises(ConfigError, match="unknown config key 'discretisation.rhoo'"):
        load_config("paper", f)
    f.write_text("[discretisation\n")
    with pytest.raises(ConfigError, match="cannot parse"):
        load_config("paper", f)
    with pytest.raises(ConfigError, match="no such file"):
        load_config("paper", tmp_path / "missing.toml")


def test_resolved_config_round_trips(tmp_path):
    cfg = load_config("published-code", overrides=["discretisation.rho=7"])
    path = cfg.write(tmp_path)
    again = load_config("paper", path)
    assert again.to_dict() == cfg.to_dict()
    assert again.hash() == cfg.hash()


def test_geometry_hash_ignores_non_geometry_keys():
    a = load_config("paper")
    b = a.with_overrides({"nominal.U_B": 50.0, "breathing.convention": "rad_per_s"})
    c = a.with_overrides({"cilia.zero_angle_right_outer_deg": 3.0})
    assert a.geometry_hash() == b.geometry_hash()
    assert a.geometry_hash() != c.geometry_hash()


def test_public_api_names_resolve():
    import squidflow

    for name in squidflow.__all__:
        assert getattr(squidflow, name) is not None


def test_hash_as_of_an_older_config_without_later_keys():
    """A result made before a section existed keeps its identity while the new keys sit at their defaults."""
    import hashlib
    import json

    cfg = load_config("paper")
    old = {s: v for s, v in cfg.to_dict().items() if s != "motility"}
    old_hash = hashlib.sha256(json.dumps(old, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    assert cfg.hash() != old_hash
    assert cfg.hash_as_of(old) == old_hash
    assert cfg.hash_as_of(None) == cfg.hash()
    # a new key away from its default is a real difference
    moved = load_config("paper", overrides={"motility.swim_speed": 30.0})
    assert moved.hash_as_of(old) == moved.hash()
    # a key the older config had still counts
    other = load_config("paper", overrides={"nominal.U_B": 130.0})
    assert other.hash_as_of(old) != old_hash
