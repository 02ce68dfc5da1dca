"""Presets and configs: Table 1/4 values, typing, range checks, overrides, TOML round trip."""

import tomllib

import pytest

from reproduce.config import KEYS, ConfigError, load_preset, parse_override, preset_names, resolve, to_toml, validate

TABLE_KEYS = ("episodes", "time_steps", "exploration", "critic_lr", "actor_lr", "gamma",
              "memory_size", "tau", "critic_layers", "actor_layers", "batch_size", "noise_std")


def test_presets_hold_every_table_row():
    assert {"ddpg", "ddpg-gwo-paper"} <= set(preset_names())
    for preset in ("ddpg", "ddpg-gwo-paper"):
        for env_id in ("RobotArm-v0", "MountainCarContinuous-v0"):
            raw = load_preset(preset, env_id)
            assert set(TABLE_KEYS) <= set(raw), (preset, env_id)
            assert raw["noise_type"] == "ou"


def test_preset_values_match_the_paper_tables():
    table1_robot = resolve("RobotArm-v0", preset="ddpg")
    assert (table1_robot["critic_lr"], table1_robot["tau"], table1_robot["batch_size"]) == (0.0005, 0.001, 128)
    assert table1_robot["critic_layers"] == [16, 16] and table1_robot["noise_std"] == 0.5
    table1_car = resolve("MountainCarContinuous-v0", preset="ddpg")
    assert (table1_car["critic_lr"], table1_car["actor_lr"], table1_car["exploration"]) == (0.002, 0.001, 0.0)
    gwo_robot = resolve("RobotArm-v0", preset="ddpg-gwo-paper")
    assert (gwo_robot["episodes"], gwo_robot["time_steps"], gwo_robot["memory_size"]) == (892, 160, 13519)
    assert gwo_robot["env_options"] == {"score_limit": None}
    gwo_car = resolve("MountainCarContinuous-v0", preset="ddpg-gwo-paper")
    assert (gwo_car["episodes"], gwo_car["time_steps"], gwo_car["batch_size"]) == (218, 490, 171)
    assert gwo_car["critic_layers"] == [63, 128] and gwo_car["tau"] == 0.00034


def test_types_are_enforced():
    good = resolve("MountainCarContinuous-v0", preset="ddpg")
    assert isinstance(good["episodes"], int) and isinstance(good["exploration"], float)
    for key, value, message in [
        ("episodes", 10.5, "must be an integer"),
        ("episodes", "ten", "must be an integer"),
        ("gamma", True, "must be a number"),
        ("critic_layers", [8, "x"], "list of layer sizes"),
        ("critic_layers", [], "list of layer sizes"),
        ("noise_type", "gaussian", "one of ou"),
    ]:
        raw = {**good, key: value}
        with pytest.raises(ConfigError, match=message):
            validate(raw)


@pytest.mark.parametrize("key, value", [
    ("gamma", 1.5), ("gamma", -0.1), ("tau", 0.0), ("critic_lr", 0.0), ("exploration", 1.01),
    ("episodes", 0), ("batch_size", 0), ("noise_std", -1.0), ("actor_layers", [0, 8]),
    ("memory_size", 0),
])
def test_out_of_range_values_are_refused(key, value):
    raw = {**resolve("MountainCarContinuous-v0", preset="ddpg"), key: value}
    with pytest.raises(ConfigError, match=f"{key} = .*out of range|must not exceed"):
        validate(raw)


def test_unknown_and_missing_keys():
    raw = resolve("MountainCarContinuous-v0", preset="ddpg")
    with pytest.raises(ConfigError, match="unknown config key 'gama'.*valid keys: episodes"):
        validate({**raw, "gama": 0.9})
    del raw["tau"]
    with pytest.raises(ConfigError, match="missing config key 'tau'"):
        validate(raw)


def test_batch_larger_than_memory_is_refused():
    with pytest.raises(ConfigError, match="batch_size"):
        resolve("MountainCarContinuous-v0", preset="ddpg", sets=["memory_size=10"])


def test_overrides_are_typed():
    assert parse_override("actor_layers=256,256") == ("actor_layers", [256, 256])
    assert parse_override("batch_size=64") == ("batch_size", 64)
    assert parse_override("gamma=0.5") == ("gamma", 0.5)
    assert parse_override("env_options.score_limit=none") == ("env_options.score_limit", "none")
    cfg = resolve("RobotArm-v0", preset="ddpg", sets=["actor_layers=256,256", "batch_size=64",
                                                       "env_options.score_limit=10"],
                  episodes=5, time_steps=30)
    assert cfg["actor_layers"] == [256, 256] and cfg["batch_size"] == 64
    assert (cfg["episodes"], cfg["time_steps"]) == (5, 30)
    assert cfg["env_options"]["score_limit"] == 10
    with pytest.raises(ConfigError, match="unknown config key 'bogus'"):
        parse_override("bogus=1")
    with pytest.raises(ConfigError, match="batch_size="):
        parse_override("batch_size=big")
    with pytest.raises(ConfigError, match="key=value"):
        parse_override("batch_size")


def test_unknown_preset_and_env_without_values():
    with pytest.raises(ConfigError, match="unknown preset 'dqn'; valid presets: ddpg, ddpg-gwo, ddpg-gwo-paper"):
        resolve("RobotArm-v0", preset="dqn")
    with pytest.raises(ConfigError, match="no values for Pendulum-v1"):
        resolve("Pendulum-v1", preset="ddpg")


def test_toml_round_trip(tmp_path):
    for preset in ("ddpg", "ddpg-gwo-paper"):
        for env_id in ("RobotArm-v0", "MountainCarContinuous-v0"):
            cfg = resolve(env_id, preset=preset)
            path = tmp_path / "c.toml"
            path.write_text(to_toml(cfg, header="a header\nover two lines"))
            assert validate(tomllib.loads(path.read_text())) == cfg
            assert resolve(env_id, config_path=path) == cfg
    assert set(cfg) == set(KEYS)


def test_malformed_and_missing_config_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("episodes = = 3\n")
    with pytest.raises(ConfigError, match="malformed TOML in .*bad.toml"):
        resolve("RobotArm-v0", config_path=bad)
    with pytest.raises(ConfigError, match="config file not found"):
        resolve("RobotArm-v0", config_path=tmp_path / "missing.toml")


def test_searched_presets_read_their_stored_search(tmp_path, monkeypatch):
    import reproduce.config as config

    monkeypatch.setattr(config, "RESULTS_DIR", tmp_path)
    with pytest.raises(ConfigError, match=r"best wolf of the stored search .*gwo-paper.*once that search"):
        resolve("RobotArm-v0", preset="ddpg-gwo")
    for preset, search, episodes in (("ddpg-gwo", "gwo-paper", 321), ("ddpg-gwo-small", "gwo-small", 123)):
        path = config.searched_preset_path("RobotArm-v0", preset)
        assert path == tmp_path / "search" / "RobotArm-v0" / search / "ddpg-gwo.toml"
        path.parent.mkdir(parents=True)
        path.write_text(to_toml(resolve("RobotArm-v0", preset="ddpg", sets=[f"episodes={episodes}"])))
        assert resolve("RobotArm-v0", preset=preset)["episodes"] == episodes


def test_scaled_presets_are_the_paper_presets_with_scale_obs_on_robot_arm_only():
    """ddpg-scaled and ddpg-gwo-paper-scaled (a documented deviation): Table 1 and Table 4
    values with scale_obs = true, for RobotArm-v0 only."""
    assert {"ddpg-scaled", "ddpg-gwo-paper-scaled"} <= set(preset_names())
    for scaled, base in (("ddpg-scaled", "ddpg"), ("ddpg-gwo-paper-scaled", "ddpg-gwo-paper")):
        cfg, plain = resolve("RobotArm-v0", preset=scaled), resolve("RobotArm-v0", preset=base)
        assert cfg["env_options"] == {**plain["env_options"], "scale_obs": True}
        assert {k: v for k, v in cfg.items() if k != "env_options"} == \
            {k: v for k, v in plain.items() if k != "env_options"}
        with pytest.raises(ConfigError, match=f"preset '{scaled}' has no values for MountainCarContinuous-v0"):
            resolve("MountainCarContinuous-v0", preset=scaled)
    assert resolve("RobotArm-v0", preset="ddpg")["env_options"] == {"score_limit": None}
    cfg = resolve("RobotArm-v0", preset="ddpg", sets=["env_options.scale_obs=true"])
    assert cfg["env_options"]["scale_obs"] is True


def test_preset_extends_refuses_cycles(tmp_path, monkeypatch):
    from reproduce import config

    (tmp_path / "a.toml").write_text('["RobotArm-v0"]\nextends = "b"\n')
    (tmp_path / "b.toml").write_text('["RobotArm-v0"]\nextends = "a"\n')
    monkeypatch.setattr(config, "PRESET_DIR", tmp_path)
    with pytest.raises(ConfigError, match="extends = 'a' must name another preset file"):
        resolve("RobotArm-v0", preset="a")
