"""Other RL libraries' documented ways of using a registered Gymnasium env, unchanged
(their docs-page examples run in tests/test_docs_examples.py; here what a page cannot
show in one block)."""

from __future__ import annotations

import pytest


def test_torchrl_parallel_env_makes_the_env_in_its_worker_processes():
    """Worker processes have not imported tendon_gym: with the package named in the id,
    Gymnasium imports it there."""
    pytest.importorskip("torchrl")
    from torchrl.envs import GymEnv, ParallelEnv

    env = ParallelEnv(2, lambda: GymEnv("tendon_gym:TendonArmStep-v2"))
    try:
        td = env.rollout(520, break_when_any_done=False)  # through an episode's end
    finally:
        env.close()
    assert tuple(td.batch_size) == (2, 520)
    assert bool(td["next", "done"].any())


def test_torchrl_gym_env_is_made_although_it_passes_frameskip():
    """TorchRL's GymEnv passes ``frameskip`` and drops it when the env refuses it with
    Python's TypeError for an unexpected keyword argument: the env's refusal is one."""
    pytest.importorskip("torchrl")
    import gymnasium as gym
    from torchrl.envs import GymEnv

    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        gym.make("TendonArm-v2", frameskip=1)
    env = GymEnv("TendonArm-v2")
    assert tuple(env.rollout(10).batch_size) == (10,)


def test_torchrl_reads_every_key_of_the_flat_info_of_the_native_vector_env():
    pytest.importorskip("torchrl")
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode
    from torchrl.envs import GymWrapper
    from torchrl.envs.libs.gym import default_info_dict_reader

    env = GymWrapper(gym.make_vec("TendonArmStep-v2", num_envs=3, info="flat",
                                  vectorization_mode="vector_entry_point",
                                  autoreset_mode=AutoresetMode.DISABLED))
    env.set_info_dict_reader(default_info_dict_reader())
    td = env.rollout(520, break_when_any_done=False)  # through the episodes' ends
    for key in ("cost", "reward_track", "termination_code", "slack"):
        assert tuple(td["next", key].shape) == (3, 520), key


def test_rllib_makes_the_plain_id_in_env_runners_that_never_imported_the_package():
    """What the libraries page shows runs there; here the registration itself: Ray Tune's
    registry knows every id whichever of tendon_gym and Ray was imported first, in every
    Ray this process starts (the registry lives in the running Ray's store), and its
    creator makes the single or the native vector env from an EnvContext-like dict."""
    ray = pytest.importorskip("ray")
    from ray.tune.registry import ENV_CREATOR, _global_registry

    import tendon_gym  # noqa: F401
    from tendon_gym.registration import VARIANTS
    from tendon_gym.vector import TendonArmVectorEnv

    for _ in range(2):  # a second session after a shutdown
        ray.init(num_cpus=1, include_dashboard=False, configure_logging=False)
        try:
            for env_id in VARIANTS:
                assert _global_registry.contains(ENV_CREATOR, env_id), env_id
            make = _global_registry.get(ENV_CREATOR, "TendonArmStep-v2")
        finally:
            ray.shutdown()
    single = make({"tendon": {"stiffness": 4e4}})
    assert single.unwrapped.config.tendon.stiffness == 4e4
    vec = make({"num_envs": 3})
    assert isinstance(vec, TendonArmVectorEnv) and vec.num_envs == 3


def test_torchrls_gymenv_with_num_envs_needs_the_flat_info_as_the_page_says():
    """With the default info TorchRL's ``GymEnv(id, num_envs=N)`` fails in its own spec
    check (the nested reward terms); the libraries page says so and gives ``info="flat"``
    (its example runs in tests/test_docs_examples.py). If TorchRL learns nested infos,
    this fails: then the page can say it works unchanged."""
    pytest.importorskip("torchrl")
    from pathlib import Path

    from torchrl.envs import GymEnv

    with pytest.raises(RuntimeError, match="expand_specs"):
        GymEnv("tendon_gym:TendonArmStep-v2", num_envs=2)
    page = (Path(__file__).resolve().parents[1] / "docs" / "libraries.md").read_text()
    row = next(line for line in page.splitlines() if line.startswith("| TorchRL |"))
    assert 'num_envs=N)` needs `info="flat"`' in row
