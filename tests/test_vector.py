"""The native vector env against single envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, VectorEnv

from tendon_gym.core.layout import TERMINATION_REASONS
from tendon_gym.env import TendonArmEnv
from tendon_gym.vector import TendonArmVectorEnv

from .conftest import assert_vector_matches_singles


def test_make_vec_returns_the_native_vector_env():
    venv = gym.make_vec("TendonArm-v1", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv, VectorEnv) and isinstance(venv.unwrapped, TendonArmVectorEnv)
    obs, info = venv.reset(seed=0)
    assert obs.shape == (3, 12) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)
    assert info["joint_angle"].shape == (3,)


@pytest.mark.fast
@pytest.mark.parametrize("task", ["random_steps", "chirp"])
def test_matches_single_envs_bit_for_bit_with_next_step_autoreset(task, rng):
    n, steps, horizon = 4, 700, 250
    venv = TendonArmVectorEnv(num_envs=n, max_episode_steps=horizon, task=task)
    singles = [gym.make("TendonArm-v1", task=task, max_episode_steps=horizon) for _ in range(n)]
    vobs, _ = venv.reset(seed=11)
    sobs = np.array([e.reset(seed=11 + i)[0] for i, e in enumerate(singles)])
    assert np.array_equal(vobs, sobs)
    actions = rng.uniform(-1, 1, size=(steps, n, 2))
    actions[:, 0] = 1.0  # env 0 terminates early (tension limit)
    n_done = assert_vector_matches_singles(venv, singles, actions)
    assert n_done > n  # autoreset was exercised


def test_same_step_autoreset_reports_final_obs():
    venv = TendonArmVectorEnv(num_envs=2, max_episode_steps=5,
                              autoreset_mode=AutoresetMode.SAME_STEP, task="step")
    venv.reset(seed=0)
    for _ in range(4):
        _, _, _, trunc, info = venv.step(np.zeros((2, 2)))
        assert not trunc.any()
    obs, _, _, trunc, info = venv.step(np.zeros((2, 2)))
    assert trunc.all() and info["_final_obs"].all()
    assert not np.array_equal(info["final_obs"][0], obs[0])


def test_bad_actions_raise():
    venv = TendonArmVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.array([[0.0, np.nan], [0.0, 0.0]]))


def test_non_finite_action_changes_nothing(rng):
    """A NaN action raises before the kernel touches any env: the state, the arrays
    already returned and the next step are as if the bad call never happened."""
    a, b = TendonArmVectorEnv(num_envs=3), TendonArmVectorEnv(num_envs=3)
    a.reset(seed=4)
    b.reset(seed=4)
    act = rng.uniform(-1, 1, (2, 3, 2))
    obs_a = a.step(act[0])[0]
    b.step(act[0])
    before = obs_a.copy()
    bad = act[1].copy()
    bad[2, 1] = np.inf
    with pytest.raises(ValueError, match="finite"):
        a.step(bad)
    assert np.array_equal(obs_a, before) and np.array_equal(a.state, b.state)
    assert np.array_equal(a.step(act[1])[0], b.step(act[1])[0])


def test_a_deep_copy_draws_from_its_own_generators(rng):
    """The kernel's autoreset draws seeds through the addresses of each env's generator;
    a copied vector env must use its own copies (not the original's) and so run the same
    episodes as the original, which must not be disturbed by it."""
    import copy

    a = TendonArmVectorEnv(num_envs=2, max_episode_steps=5)
    ref = TendonArmVectorEnv(num_envs=2, max_episode_steps=5)
    a.reset(seed=9)
    ref.reset(seed=9)
    acts = rng.uniform(-1, 1, (23, 2, 2))
    for x in acts[:3]:
        a.step(x)
        ref.step(x)
    b = copy.deepcopy(a)
    for x in acts[3:]:  # four autoresets, each drawing a seed
        ob = b.step(x)[0]
        oa = a.step(x)[0]
        assert np.array_equal(oa, ob) and np.array_equal(oa, ref.step(x)[0])


@pytest.mark.fast
def test_simd_chunks_match_single_envs_with_mixed_plants(rng):
    """70 envs: one full SIMD chunk of 64 plus a remainder, run by the parallel kernel,
    with per-env substeps (2/4/5/8: substep by substep in the mixed blocks, in runs of
    four and one in the single envs), path friction on some and a disturbance on others;
    each env must match its own single env bit for bit."""
    from dataclasses import replace

    from tendon_gym.core.config import EnvConfig
    from tendon_gym.core.params import DisturbanceParams, SimParams, TendonParams

    n, horizon = 70, 80
    base = EnvConfig.from_overrides(task="random_steps")
    configs = []
    for i in range(n):
        cfg = base
        if i % 4:
            cfg = replace(cfg, sim=SimParams(substeps=(8, 2, 5)[i % 4 - 1]))
        if i % 5 == 0:
            cfg = replace(cfg, tendon=TendonParams(path_friction=2.0, friction_velocity=0.05))
        if i % 7 == 0:
            cfg = replace(cfg, disturbance=DisturbanceParams(kind="noise", magnitude=2.0))
        configs.append(cfg)
    venv = TendonArmVectorEnv(num_envs=n, max_episode_steps=horizon, configs=configs)
    singles = [gym.wrappers.TimeLimit(TendonArmEnv(config=c), horizon) for c in configs]
    vobs, _ = venv.reset(seed=5)
    sobs = np.array([e.reset(seed=5 + i)[0] for i, e in enumerate(singles)])
    assert np.array_equal(vobs, sobs)
    actions = rng.uniform(-1, 1, size=(2 * horizon, n, 2))
    assert assert_vector_matches_singles(venv, singles, actions) >= n


def test_partial_reset_after_an_autoreset_leaves_the_other_envs_running():
    """reset(options={"reset_mask": ...}) after envs were autoreset inside a step must not
    restart the envs it leaves out (the done flags of past steps are not kept)."""
    from tendon_gym.core.layout import S_STEP

    venv = TendonArmVectorEnv(num_envs=2, max_episode_steps=3, task="step")
    venv.reset(seed=0)
    z = np.zeros((2, 2))
    for _ in range(3):
        _, _, _, trunc, _ = venv.step(z)
    assert trunc.all()
    venv.step(z)  # both start afresh (step 0)
    venv.step(z)  # step 1
    venv.reset(options={"reset_mask": np.array([True, False])})
    venv.step(z)
    assert venv.state[:, S_STEP].tolist() == [1.0, 2.0]


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_returned_arrays_are_never_written_again(mode, rng):
    """step() hands out the kernel's output arrays without copying them; later steps,
    autoresets and resets must write new ones."""
    venv = TendonArmVectorEnv(num_envs=3, max_episode_steps=4, autoreset_mode=mode)
    obs0, info0 = venv.reset(seed=0)
    out = venv.step(rng.uniform(-1, 1, (3, 2)))
    saved = [np.copy(x) for x in out[:4]]
    saved_info = {k: np.copy(v) for k, v in out[4].items() if k != "final_obs"}
    for _ in range(6):  # through the truncation and the autoreset
        venv.step(rng.uniform(-1, 1, (3, 2)))
    venv.reset(options={"reset_mask": np.array([True, False, False])})
    for x, y in zip(out[:4], saved, strict=True):
        assert np.array_equal(x, y)
    for k, v in saved_info.items():
        assert np.array_equal(out[4][k], v), k
    assert np.array_equal(obs0, venv.reset(seed=0)[0])


def test_vector_info_has_every_key_of_the_single_env_info():
    import gymnasium as gym
    import numpy as np

    from tendon_gym.vector import TendonArmVectorEnv

    single = gym.make("TendonArmStep-v1")
    venv = TendonArmVectorEnv(num_envs=2, task="step", max_episode_steps=500)
    single.reset(seed=0)
    venv.reset(seed=0)
    pull = np.array([[1.0, 1.0], [0.1, 0.1]], dtype=np.float32)  # env 0 hits the limit
    for _ in range(500):
        _, _, term, _, s_info = single.step(pull[0])
        _, _, vterm, _, v_info = venv.step(pull)
        # every single-env key (and the reason's code, layout.TERMINATION_REASONS)
        assert set(s_info) <= set(v_info), set(s_info) - set(v_info)
        assert set(s_info["reward_terms"]) <= set(v_info["reward_terms"])
        for k in ("cost", "joint_angle", "tension_flexor"):
            assert v_info[k][0] == s_info[k]
        if term:
            assert vterm[0] and not vterm[1]
            codes = v_info["termination_code"]
            assert TERMINATION_REASONS[int(codes[0])] == s_info["termination_reason"]
            assert codes[1] == 0
            assert v_info["termination_reason"][0] == s_info["termination_reason"]
            assert v_info["_termination_reason"].tolist() == [True, False]
            break
        assert "termination_reason" not in v_info  # (only in a step with a termination)
    assert term


def test_num_threads_settings_give_identical_trajectories_and_are_validated():
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.3, 0.5, (40, 130, 2))
    outs = []
    for threads in (None, 1, 2):
        venv = gym.make_vec("TendonArm-v1", num_envs=130, vectorization_mode="vector_entry_point",
                            num_threads=threads)
        venv.reset(seed=3)
        outs.append(np.array([venv.step(a)[0] for a in acts]))
    np.testing.assert_array_equal(outs[0], outs[1])
    np.testing.assert_array_equal(outs[0], outs[2])
    with pytest.raises(ValueError, match="num_threads"):
        TendonArmVectorEnv(num_envs=130, num_threads=0)


def _drive(tc, calls: int, cost: dict[int, float], modes: list[int]) -> list[int]:
    """``calls`` calls of the chooser at these seconds a call per mode (0 serial, 1
    parallel), appended to ``modes``."""
    for _ in range(calls):
        m = tc.pick()
        tc.record(m, cost[m], m != (modes[-1] if modes else -1))
        modes.append(m)
    return modes


def test_thread_chooser_uses_the_faster_mode_and_notices_a_change():
    from tendon_gym.core.batch import ThreadChooser

    tc = ThreadChooser(period=8, probe=3, max_period=64)
    speed = {0: 1.0, 1: 0.5}  # seconds per call: parallel faster (alone)
    modes = _drive(tc, 400, speed, [])
    assert np.mean(modes[-200:]) > 0.95  # parallel nearly always
    speed[1] = 20.0  # another process arrives: parallel collapses
    _drive(tc, 400, speed, modes)
    assert np.mean(modes[-200:]) < 0.05  # serial nearly always


def test_a_new_envs_first_steps_stay_serial_where_the_parallel_kernel_is_slow():
    """Next to a busy process the parallel kernel's calls take milliseconds: the first
    150 steps of a new 1024-env batch (0.2 ms serial) make no parallel call, and the
    probes cost under a tenth of the time after."""
    from tendon_gym.core.batch import ThreadChooser

    cost = {0: 2e-4, 1: 1e-2}
    modes = _drive(ThreadChooser(), 20000, cost, [])
    assert sum(modes[:150]) == 0 and 1 in modes  # timed once the serial time pays for it
    spent = [cost[m] for m in modes]
    assert sum(s for m, s in zip(modes, spent, strict=True) if m == 1) < 0.1 * sum(spent)


@pytest.mark.fast
@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_every_autoreset_mode_is_gymnasiums_own_bit_for_bit(mode):
    """The native vector env against Gymnasium's SyncVectorEnv of the same env, in each
    autoreset mode, through terminations and truncations: the same observations,
    rewards and flags (and final observations), every step. In DISABLED mode the caller
    resets the done envs with a mask, and stepping a done env is refused."""
    n, steps = 4, 400
    kw = {"max_episode_steps": 150}
    ours = gym.make_vec("TendonArmStep-v2", num_envs=n, vectorization_mode="vector_entry_point",
                        autoreset_mode=mode, **kw)
    theirs = gym.make_vec("TendonArmStep-v2", num_envs=n, vectorization_mode="sync",
                          vector_kwargs={"autoreset_mode": mode}, **kw)
    assert ours.metadata["autoreset_mode"] == mode
    a_obs, _ = ours.reset(seed=11)
    b_obs, _ = theirs.reset(seed=11)
    assert np.array_equal(a_obs, b_obs)
    rng = np.random.default_rng(0)
    seen = {"term": 0, "trunc": 0}
    for _ in range(steps):
        act = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        act[0] = (1.0, -1.0)  # env 0 pulls into the tension limit: terminations
        a, b = ours.step(act), theirs.step(act)
        for x, y in zip(a[:4], b[:4], strict=True):
            assert np.array_equal(x, y)
        seen["term"] += int(a[2].sum())
        seen["trunc"] += int(a[3].sum())
        if mode == AutoresetMode.SAME_STEP and "final_obs" in b[4]:
            done = b[4]["_final_obs"]
            assert np.array_equal(a[4]["_final_obs"], done)
            for i in np.flatnonzero(done):
                assert np.array_equal(a[4]["final_obs"][i], b[4]["final_obs"][i])
        if mode == AutoresetMode.DISABLED and (a[2] | a[3]).any():
            done = a[2] | a[3]
            with pytest.raises(RuntimeError, match="reset them first"):
                ours.step(act)
            a_obs, _ = ours.reset(options={"reset_mask": done})
            b_obs, _ = theirs.reset(options={"reset_mask": done})
            assert np.array_equal(a_obs, b_obs)
    assert seen["term"] > 0 and seen["trunc"] > 0


@pytest.mark.parametrize("fmt", ["flat", "cost"])
def test_the_flat_and_cost_infos_hold_numbers_only_and_match_the_single_env(fmt):
    """``info="flat"``: every value a number at the top level (the reward terms as
    ``reward_<term>``, the termination as its code), in the single env and, as arrays
    with Gymnasium's ``_key`` masks, in the native vector env; ``info="cost"``: the cost
    only. Both carry the same values as the full info."""
    single = gym.make("TendonArmStep-v2", info=fmt)
    full = gym.make("TendonArmStep-v2")
    venv = TendonArmVectorEnv(num_envs=2, task="step", info=fmt)
    single.reset(seed=0)
    full.reset(seed=0)
    venv.reset(seed=0)
    a = np.array([0.3, 0.1], dtype=np.float32)
    for _ in range(5):
        _, _, _, _, s = single.step(a)
        _, _, _, _, f = full.step(a)
        _, _, _, _, v = venv.step(np.stack([a, a]))
    # NumPy scalars (they have a dtype: TorchRL's info reader needs one)
    assert all(isinstance(x, (np.floating, np.integer)) for x in s.values())
    assert {k for k in v if not k.startswith("_")} == set(s)
    assert all(v["_" + k].all() for k in s)
    for k, x in s.items():
        assert v[k][0] == x, k
        want = (f["reward_terms"][k[len("reward_"):]] if k.startswith("reward_") else
                float(f["slack"]) if k == "slack" else 0 if k == "termination_code"
                else f[k])
        assert x == want, k
    if fmt == "cost":
        assert set(s) == {"cost"}
    with pytest.raises(ValueError, match="info must be one of"):
        gym.make("TendonArm-v2", info="nested")


#: keys a wrapper outside the env adds (rl-zoo3, once imported, patches Gymnasium's
#: TimeLimit of the whole process to add this one)
FOREIGN = ("TimeLimit.truncated", "_TimeLimit.truncated")


def _same_info(ours: dict, theirs: dict, path: str = "") -> None:
    """Every key of SyncVectorEnv's info is in ours with the same mask, and the same value
    wherever the mask is set (ours may hold more: the termination code)."""
    theirs = {k: v for k, v in theirs.items() if k not in FOREIGN}
    for k, v in theirs.items():
        assert k in ours, path + k
        if isinstance(v, dict):
            _same_info(ours[k], v, f"{path}{k}.")
        elif k.startswith("_"):
            assert np.array_equal(ours[k], v), path + k
    for k, v in theirs.items():
        if isinstance(v, dict) or k.startswith("_"):
            continue
        mask = theirs.get("_" + k, np.ones(len(v), dtype=bool))
        for i in np.flatnonzero(mask):
            a, b = ours[k][i], v[i]
            assert (np.array_equal(a, b) if isinstance(b, np.ndarray) else a == b), (
                path + k, i, a, b)


@pytest.mark.parametrize("mode", list(AutoresetMode))
@pytest.mark.parametrize("randomize", [None, {"tendon.stiffness": (0.8, 1.2)}])
def test_every_autoreset_modes_infos_are_gymnasiums_own(mode, randomize):
    """The infos of the native vector env against SyncVectorEnv's of the same env, in
    each autoreset mode, with and without a plant drawn per episode: the same keys,
    masks and values (a partial reset's, SAME_STEP's final_info, the drawn values)."""
    n, kw = 3, {"max_episode_steps": 60, "randomize": randomize}
    ours = gym.make_vec("TendonArmStep-v2", num_envs=n, vectorization_mode="vector_entry_point",
                        autoreset_mode=mode, **kw)
    theirs = gym.make_vec("TendonArmStep-v2", num_envs=n, vectorization_mode="sync",
                          vector_kwargs={"autoreset_mode": mode}, **kw)
    _same_info(ours.reset(seed=5)[1], theirs.reset(seed=5)[1])
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(200):
        act = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        act[0] = (1.0, -1.0)  # terminations
        a, b = ours.step(act), theirs.step(act)
        _same_info(a[4], b[4])
        done = a[2] | a[3]
        ends += int(done.sum())
        if mode == AutoresetMode.DISABLED and done.any():
            _same_info(ours.reset(options={"reset_mask": done})[1],
                       theirs.reset(options={"reset_mask": done})[1])
    assert ends > 0


def test_the_flat_info_with_a_drawn_plant_reads_in_torchrls_info_reader():
    """``info="flat"`` with ``randomize``: numbers only, the drawn values at the resets,
    what TorchRL's default info reader takes, single env and native vector env alike."""
    pytest.importorskip("torchrl")
    from torchrl.envs import GymWrapper
    from torchrl.envs.gym_like import default_info_dict_reader

    kw = {"info": "flat", "randomize": {"link.inertia": (0.9, 1.1)}}
    single = gym.make("TendonArmStep-v2", **kw)
    _, info = single.reset(seed=0)
    assert all(np.isscalar(v) and hasattr(v, "dtype") for v in info.values())
    assert "randomized_link_inertia" in info
    env = GymWrapper(gym.make("TendonArmStep-v2", **kw))
    env.set_info_dict_reader(default_info_dict_reader(["cost", "randomized_link_inertia"]))
    td = env.rollout(5)
    assert td["next", "cost"].shape[0] == 5
    venv = TendonArmVectorEnv(num_envs=2, task="step", **kw)
    _, info = venv.reset(seed=0)
    assert info["_randomized_link_inertia"].all()
    _, _, _, _, info = venv.step(np.zeros((2, 2), dtype=np.float32))
    assert "randomized_link_inertia" not in info  # (drawn at a reset only)
    assert all(isinstance(v, np.ndarray) and v.dtype != object for v in info.values())
