"""Training helpers without training: the action low-pass, task mixes, schedules, batched
rollouts and config validation."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from tendon_gym.agents.common.rollout import ConstantPolicy, run_episode, run_episodes
from tendon_gym.agents.controllers.baseline import BaselineController
from tendon_gym.agents.learning.envs import env_kwargs_for, make_train_env, split
from tendon_gym.agents.learning.lowpass import LowPass, LowPassPolicy, lowpass_alpha
from tendon_gym.agents.learning.models import schedules
from tendon_gym.agents.learning.recipes import RECIPES, RunSpec, default_config, validate_config

from tendon_gym.core.layout import holding_action
from tendon_gym.vector import TendonArmVectorEnv


class Recorder:
    """A stand-in model that keeps the observation it was given."""

    def predict(self, x, deterministic=True):
        self.seen = x
        return np.zeros(np.shape(x)[:-1] + (2,), dtype=np.float32), None


def test_lowpass_is_a_first_order_filter_with_the_stated_cutoff():
    dt, fc = 0.002, 20.0
    alpha = lowpass_alpha(fc, dt)
    assert alpha == pytest.approx(1 - math.exp(-2 * math.pi * fc * dt))
    f = LowPass(alpha)
    y = [f(np.ones(2))[0, 0] for _ in range(200)]
    # step response 1 − (1 − α)^k: 63 % after τ = 1/(2π f_c) = 8 ms = 4 steps
    assert y[0] == pytest.approx(alpha)
    k63 = int(np.argmax(np.array(y) >= 1 - math.exp(-1)))
    assert abs(k63 * dt - 1 / (2 * math.pi * fc)) <= dt
    assert y[-1] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="cutoff_hz"):
        lowpass_alpha(-1.0, dt)


def test_lowpass_policy_limits_the_action_rate_and_restarts_at_the_held_action():
    env = gym.make("TendonArmStep-v1")
    obs, _ = env.reset(seed=0)
    held = obs[10:12].copy()
    bang = LowPassPolicy(ConstantPolicy(np.array([1.0, -1.0])), alpha=0.2, residual=False)
    a, _ = bang.predict(obs, episode_start=np.ones(1, bool))
    assert np.allclose(a, held + 0.2 * (np.array([1.0, -1.0]) - held), atol=1e-6)
    ep = run_episode(env, bang, seed=0)
    v = np.stack([ep.voltage_flexor, ep.voltage_extensor]) / 10.0
    assert np.abs(np.diff(v, axis=1)).max() <= 0.2 * 2 + 1e-6  # |Δa| ≤ α |u − y| ≤ 2α
    # with the holding offset a zero output holds the pretension: no slack
    cfg = env.unwrapped.config
    hold = LowPassPolicy(ConstantPolicy(np.zeros(2)), 0.2, False, holding_action(cfg))
    ep = run_episode(env, hold, seed=0)
    assert ep.slack.sum() == 0 and ep.tension_flexor.min() > 5.0
    zero = run_episode(env, ConstantPolicy(np.zeros(2)), seed=0)
    assert zero.slack.sum() > 100


def _same_episode(a, b) -> None:
    """Every recorded array of two episodes equal, the reward terms included."""
    for k in ("theta", "reference", "tension_flexor", "tension_extensor", "voltage_flexor",
              "voltage_extensor", "reward", "slack", "cost"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.terms.keys() == b.terms.keys()
    for k in a.terms:
        assert np.array_equal(a.terms[k], b.terms[k]), f"reward term {k}"
    assert (a.terminated, a.termination_reason) == (b.terminated, b.termination_reason)


def test_batched_rollouts_equal_single_env_rollouts():
    venv = TendonArmVectorEnv(num_envs=3, task="step", max_episode_steps=500)
    env = gym.make("TendonArmStep-v1")
    batched = run_episodes(venv, BaselineController(venv), [5, 6, 7])
    for ep, s in zip(batched, [5, 6, 7], strict=True):
        _same_episode(ep, run_episode(env, BaselineController(env), seed=s))
        assert len(ep.cost) == 500
    # a weak flexor pull and an idle extensor: tendons go slack at some steps and below
    # the slack band at others, so the slack flags and the slack cost term differ (the
    # info flag and the reward term share the name "slack"; a batched rollout once
    # recorded both into one list, interleaved)
    pull = ConstantPolicy(np.array([0.1, 0.0], dtype=np.float32))
    for ep, s in zip(run_episodes(venv, pull, [5, 6, 7]), [5, 6, 7], strict=True):
        single = run_episode(env, pull, seed=s)
        _same_episode(ep, single)
        assert 0 < single.slack.sum() < (single.terms["slack"] > 0).sum() < 500


def test_batched_rollouts_stop_each_env_at_its_own_end():
    venv = TendonArmVectorEnv(num_envs=2, task="step", max_episode_steps=500)
    pull = ConstantPolicy(np.array([1.0, 1.0]))  # hits the tension limit
    eps = run_episodes(venv, pull, [0, 1])
    for ep in eps:
        assert ep.terminated and ep.termination_reason == "tension_limit"
        assert len(ep.cost) < 500 and ep.cost[-1] > 25.0 * (500 - len(ep.cost))


def test_task_mix_splits_the_envs_in_proportion():
    assert split({"random_steps": 3, "chirp": 1}, 16) == ["random_steps"] * 12 + ["chirp"] * 4
    assert len(split({"a": 1, "b": 1, "c": 1}, 32)) == 32
    spec = RunSpec(algo="ppo", config={**default_config("ppo"),
                                       "task_mix": {"random_steps": 1, "sine": 1}})
    cfgs = env_kwargs_for(spec, 4)["configs"]
    assert [c.task.kind for c in cfgs] == ["random_steps", "random_steps", "sine", "sine"]


def test_lin_schedules_fall_to_zero():
    hp = schedules({"learning_rate": "lin_1e-3", "n_steps": 8})
    assert hp["n_steps"] == 8
    assert hp["learning_rate"](1.0) == pytest.approx(1e-3)
    assert hp["learning_rate"](0.25) == pytest.approx(2.5e-4)


@pytest.mark.parametrize(("change", "message"), [
    ({"task_mix": {"random_step": 1}, "task_weights": None}, "did you mean 'random_steps'"),
    ({"selection_mix": {"stepp": 1}}, "selection_mix: unknown task 'stepp'"),
    ({"selection_mix": {"step": 0}}, "selection_mix: weight of step"),
    ({"action_offset": "hold", "action_filter": None}, "needs an action_filter"),
    ({"hyperparameters": {"learning_rate": "lin_x"}}, "lin_<number>"),
    ({"eval_episodes": 0}, "positive integer"),
    ({"residual_scale": -1}, "residual_scale"),
    ({"action_filter": {"cutoff_hz": 20, "washout_s": 1}}, "cutoff_hz: F"),
    ({"task_weights": {"sine": 2}, "task_mix": {"step": 1, "moves": 1}},
     "'sine' is not in the task_mix"),
    ({"task_weights": {"chirp": -1}}, "task_weights.chirp must be a positive number"),
    ({"task_weights": {"chirp": 2}, "task_mix": None}, "over the tasks of a task_mix"),
])
def test_validate_config_names_the_problem(change, message):
    cfg = {**default_config("ppo"), **change}
    with pytest.raises(ValueError, match=message):
        validate_config(cfg, "ppo")


def test_every_recipe_file_is_a_recipe_name():
    assert set(RECIPES) == {"ppo", "sac", "ppo_residual", "sac_residual"}


@pytest.mark.parametrize("name", RECIPES)
def test_shipped_recipes_validate(name):
    import yaml
    from tendon_gym.agents.learning.recipes import config_path

    cfg = yaml.safe_load(config_path(name).read_text())
    validate_config(cfg, cfg["algo"])


def test_error_features_are_the_sensed_error_in_training_and_in_the_policy():
    """``obs_features: error``: the training wrapper appends θ_ref − θ_pot and its rate to
    every observation (terminal ones included), within the declared bounds, and the
    evaluation policy hands the model the same 14 numbers."""
    from tendon_gym.agents.learning.features import FeaturesVecEnv, error_features
    from tendon_gym.agents.learning.policies import SB3Policy
    from tendon_gym.agents.learning.sb3_vec import TendonArmSB3VecEnv

    from tendon_gym.core.layout import O_POT, O_POT_RATE, O_REF, O_REF_RATE

    venv = FeaturesVecEnv(TendonArmSB3VecEnv(4, max_episode_steps=30, task="step"))
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (4, 14) and venv.observation_space.shape == (14,)
    for _ in range(30):
        obs, _, done, infos = venv.step(np.full((4, 2), 0.3, dtype=np.float32))
        assert venv.observation_space.contains(obs[0])
    assert done.all() and infos[0]["terminal_observation"].shape == (14,)
    o = obs[1]
    assert o[12] == pytest.approx(o[O_REF] - o[O_POT]) and o[13] == pytest.approx(
        o[O_REF_RATE] - o[O_POT_RATE])

    rec = Recorder()
    SB3Policy(rec, None, "error").predict(obs[1, :12])
    np.testing.assert_array_equal(rec.seen, error_features(obs[1, :12]))
    with pytest.raises(ValueError, match="obs_features"):
        validate_config({**default_config("ppo"), "obs_features": "errors"}, "ppo")


def test_error_integral_is_the_same_leaky_sum_in_training_and_in_the_policy():
    """``obs_features: error_integral``: the 15th feature is I_t = e^(−dt/τ) I_{t−1} +
    e_t dt of the sensed error, restarted with each episode, continued into the final
    observation, and the evaluation policy, told where episodes start, computes the same."""
    import math

    from tendon_gym.agents.learning.features import INTEGRAL_TAU, FeaturesVecEnv
    from tendon_gym.agents.learning.policies import SB3Policy
    from tendon_gym.agents.learning.sb3_vec import TendonArmSB3VecEnv

    n = 80  # steps per episode: the 25° step comes at step 50
    venv = FeaturesVecEnv(TendonArmSB3VecEnv(3, max_episode_steps=n, task="step"),
                          "error_integral")
    venv.seed(1)
    obs = [venv.reset()]
    finals = []
    for _ in range(n + 15):  # one episode boundary
        o, _, done, infos = venv.step(np.full((3, 2), 0.4, dtype=np.float32))
        obs.append(o)
        if done.any():
            finals.append(infos[0]["terminal_observation"])
    assert venv.observation_space.shape == (15,) and len(finals) == 1
    dt = venv.get_attr("config")[0].sim.dt
    decay = math.exp(-dt / INTEGRAL_TAU)
    seq = [x[0] for x in obs[:n]] + [finals[0]]  # env 0's first episode
    integral = 0.0
    for x in seq:
        integral = decay * integral + dt * float(x[12])
        assert x[14] == pytest.approx(integral, rel=1e-5, abs=1e-9)
    assert abs(integral) > 1e-3  # the step's error has wound it up
    assert obs[n][0][14] == pytest.approx(dt * float(obs[n][0][12]), rel=1e-5)  # restarted

    rec = Recorder()
    policy = SB3Policy(rec, None, "error_integral", dt)
    for t in range(n + 15):
        policy.predict(obs[t][:, :12], episode_start=np.full(3, t in (0, n)))
        np.testing.assert_allclose(rec.seen, obs[t], rtol=1e-5, atol=1e-9)


def test_rate_shaping_charges_the_l1_change_of_the_applied_action():
    """``rate_shaping: k``: the training reward is the env's minus k Σ|Δa| of the applied
    action, across an autoreset too (the final observation carries that step's action,
    and the new episode starts from the held action)."""
    from tendon_gym.agents.learning.sb3_vec import TendonArmSB3VecEnv
    from tendon_gym.agents.learning.shaping import ActionRateShaping

    acts = np.array([[0.1, 0.2], [0.5, -0.3], [0.2, 0.2], [0.9, 0.0], [0.1, 0.1],
                     [0.4, 0.4]], dtype=np.float32)

    def run(k):
        venv = TendonArmSB3VecEnv(2, max_episode_steps=5, task="step")
        venv = ActionRateShaping(venv, k) if k else venv
        venv.seed(0)
        venv.reset()
        return [venv.step(np.stack([a, a]))[1:3] for a in acts]

    plain, shaped = run(0.0), run(2.0)
    hold = np.float32(holding_action(TendonArmVectorEnv(1, task="step").configs[0]))
    prev = np.full(2, hold)
    for a, (r0, done), (r1, _) in zip(acts, plain, shaped, strict=True):
        np.testing.assert_allclose(r0 - r1, 2.0 * np.abs(a - prev).sum(), rtol=1e-5, atol=1e-6)
        prev = np.full(2, hold) if done[0] else a
    assert plain[4][1].all()  # the 5-step episodes ended inside the run


def test_termination_penalty_charges_terminations_not_truncations():
    """``termination_penalty: k``: a terminating step's training reward is the env's minus
    k; every other step's, and a time-limit truncation's, is the env's own."""
    from tendon_gym.agents.learning.sb3_vec import TendonArmSB3VecEnv
    from tendon_gym.agents.learning.shaping import TerminationPenalty

    def run(k, steps, max_steps):
        venv = TendonArmSB3VecEnv(1, max_episode_steps=max_steps, task="step")
        venv = TerminationPenalty(venv, k) if k else venv
        venv.seed(0)
        venv.reset()
        out = []
        for _ in range(steps):  # full flexor, no extensor: the joint runs into its limit
            _, r, done, infos = venv.step(np.array([[1.0, -1.0]], dtype=np.float32))
            out.append((float(r[0]), bool(done[0]), infos[0].get("TimeLimit.truncated")))
            if done[0]:
                break
        return out

    plain, shaped = run(0.0, 2000, 2000), run(300.0, 2000, 2000)
    assert plain[-1][1] and not plain[-1][2], "the joint never reached its limit"
    assert len(plain) == len(shaped) > 1
    for (r0, *_), (r1, *_) in zip(plain[:-1], shaped[:-1], strict=True):
        assert r1 == r0
    assert shaped[-1][0] == pytest.approx(plain[-1][0] - 300.0)
    truncated = run(300.0, 3, 3), run(0.0, 3, 3)
    assert truncated[0][-1][2] and truncated[0] == truncated[1]


def test_hold_shaping_charges_the_rest_error_once_a_target_is_held():
    """``hold_shaping``: the training reward is the env's minus k (θ_pot − θ_ref)² from the
    ``after``-th step of an unchanged reference on, and the env's own before it, after a
    reference change and in a new episode's first steps."""
    from tendon_gym.agents.learning.sb3_vec import TendonArmSB3VecEnv
    from tendon_gym.agents.learning.shaping import HoldShaping

    from tendon_gym.core.layout import O_POT, O_REF

    def run(k, cap=None):
        venv = TendonArmSB3VecEnv(1, max_episode_steps=150,
                                  task={"kind": "step", "step_time": 0.1})
        venv = HoldShaping(venv, k, 40, cap) if k else venv
        venv.seed(0)
        obs = venv.reset()
        out = []
        for _ in range(200):  # the holding action: the joint stays near 0
            nxt, r, done, infos = venv.step(np.zeros((1, 2), dtype=np.float32))
            last = infos[0]["terminal_observation"] if done[0] else nxt[0]
            out.append((float(r[0]), float(last[O_POT] - last[O_REF]), float(last[O_REF])))
            obs = nxt
        return out, obs

    (plain, _), (shaped, _) = run(0.0), run(1000.0)
    pen = np.array([p[0] - s[0] for p, s in zip(plain, shaped, strict=True)])
    err = np.array([p[1] for p in plain])
    ref = np.array([p[2] for p in plain])
    step = int(np.flatnonzero(np.diff(ref) != 0)[0]) + 1  # the first step at the new target
    assert ref[step] > 0.3 and step == 49
    charged = np.zeros(200, dtype=bool)
    charged[39:step] = True               # the 40th step and on of the zero target
    charged[step + 40:150] = True         # the 40th step after it on, to the end
    charged[150 + 39:150 + step] = True   # the new episode's zero target, 40 steps on
    assert np.allclose(pen[~charged], 0.0, atol=1e-4)
    assert np.allclose(pen[charged], 1000.0 * err[charged] ** 2, rtol=1e-4, atol=1e-4)
    assert pen[step + 40:150].min() > 50.0  # 0.4 rad short: 1000 x 0.16
    # with a cap of 0.1 rad the charge is k min(e², 0.01): the far rest error pays 10
    capped, _ = run(1000.0, cap=0.1)
    pen_c = np.array([p[0] - s[0] for p, s in zip(plain, capped, strict=True)])
    assert np.allclose(pen_c[~charged], 0.0, atol=1e-4)
    assert np.allclose(pen_c[charged], 1000.0 * np.minimum(err[charged] ** 2, 0.01),
                       rtol=1e-4, atol=1e-4)
    assert np.allclose(pen_c[step + 40:150], 10.0, rtol=1e-4)
    assert (err[39:step] ** 2 < 0.01).all()  # near 0 the cap does not bind


def test_task_weights_scale_the_rewards_of_their_tasks_envs():
    """``task_weights: {step: 4}``: the training env's step envs get 4 × the reward they
    get without it, the other tasks' envs the same reward, step for step."""
    cfg = {**default_config("ppo"), "normalize": False, "obs_features": None,
           "task_mix": {"random_steps": 1, "step": 1}, "task_weights": None}
    tasks = split(cfg["task_mix"], 4)

    def rewards(config):
        venv = make_train_env(RunSpec(algo="ppo", n_envs=4, seed=3, config=config))
        venv.reset()
        rng = np.random.default_rng(0)
        return np.array([venv.step(rng.uniform(-1, 1, (4, 2)).astype(np.float32))[1]
                         for _ in range(50)])

    plain, weighted = rewards(cfg), rewards({**cfg, "task_weights": {"step": 4.0}})
    for i, task in enumerate(tasks):
        np.testing.assert_allclose(weighted[:, i], (4.0 if task == "step" else 1.0)
                                   * plain[:, i], rtol=1e-6)
    assert np.abs(plain).max() > 0


def test_sac_resumes_with_its_replay_buffer(tmp_path):
    """A SAC checkpoint carries the replay buffer, and ``resume`` loads it: without it the
    resumed run would take gradient steps on a nearly empty buffer."""
    from tendon_gym.agents.learning.checkpoints import REPLAY_BUFFER
    from tendon_gym.agents.learning.envs import make_train_env
    from tendon_gym.agents.learning.models import build_model
    from tendon_gym.agents.learning.recipes import merge
    from tendon_gym.agents.learning.training import train

    cfg = merge(default_config("sac"), {
        "eval_freq": 200, "checkpoint_freq": 200, "eval_episodes": 1,
        "hyperparameters": {"learning_starts": 100, "buffer_size": 2000, "batch_size": 32}})
    spec = RunSpec(algo="sac", env_id="TendonArmStep-v1", decisions=400, n_envs=1,
                   out=tmp_path / "sac", config=cfg, progress=False)
    train(spec)
    assert (spec.out / "checkpoints" / REPLAY_BUFFER).exists()
    venv = make_train_env(spec)
    model, done, _ = build_model(spec, venv, resume=True)
    assert done >= 200 and model.replay_buffer.size() == done  # one transition a step
    venv.close()


def test_selection_score_weights_each_task_by_its_share_of_the_episodes():
    from tendon_gym.agents.learning.selection import selection_score

    ref = np.array([1000.0, 3000.0, 2000.0, 50.0])
    cost = np.array([900.0, 2700.0, 1800.0, 100.0])  # random steps 0.9x, the step 2x
    tasks = ["random_steps"] * 3 + ["step"]
    assert selection_score(cost, ref, tasks) == pytest.approx(0.75 * 0.9 + 0.25 * 2.0)
    # one task: the ratio of the means, so the same choice as the mean cost
    assert selection_score(cost[:3], ref[:3], tasks[:3]) == pytest.approx(5400 / 6000)


def test_selection_mix_picks_the_best_model_on_its_score(tmp_path):
    """With a ``selection_mix`` the model-selection episodes split over its tasks and the
    saved best model is the one with the lowest ratio score, recomputed here from the
    saved model on the same episodes."""
    from tendon_gym.agents.learning.curves import read_curve
    from tendon_gym.agents.learning.envs import make_eval_env
    from tendon_gym.agents.learning.policies import load_policy
    from tendon_gym.agents.learning.recipes import merge
    from tendon_gym.agents.learning.selection import EVAL_SEED, selection_score
    from tendon_gym.agents.learning.training import train

    cfg = merge(default_config("ppo"), {
        "eval_freq": 128, "checkpoint_freq": 512, "eval_episodes": 4,
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1}})
    cfg["selection_mix"] = {"step": 1, "sine": 1}  # (merge would add the default's tasks)
    # the score recomputed below: the mean ratio to the paper's controller
    cfg.update(selection_score="mean", selection_reference="baseline-colocated")
    spec = RunSpec(algo="ppo", env_id="TendonArmStep-v1", decisions=512, n_envs=2,
                   out=tmp_path / "run", config=cfg, progress=False)
    train(spec)
    curve = read_curve(spec.out / "learning_curve.csv")
    assert len(curve["eval_score"]) == 4
    venv = make_eval_env(spec, 4)
    assert [c.task.kind for c in venv.configs] == ["step", "step", "sine", "sine"]
    seeds = [EVAL_SEED + i for i in range(4)]
    ref = np.array([e.total_cost for e in run_episodes(venv, BaselineController(venv), seeds)])
    best = load_policy(str(spec.out), venv, best=True)
    cost = np.array([e.total_cost for e in run_episodes(venv, best, seeds)])
    score = selection_score(cost, ref, ["step", "step", "sine", "sine"])
    assert score == pytest.approx(curve["eval_score"].min(), rel=1e-9)
    assert not np.allclose(curve["eval_score"], curve["eval_cost_mean"])


def test_geomean_selection_scores_each_evaluation_on_its_ratios_geometric_mean(tmp_path):
    """``selection_score: geomean``: every evaluation's score is the geometric mean of its
    tasks' ratios (the curve's ratio columns), not their largest or their mean."""
    from tendon_gym.agents.learning.curves import read_curve
    from tendon_gym.agents.learning.recipes import merge
    from tendon_gym.agents.learning.training import train

    cfg = merge(default_config("ppo"), {
        "eval_freq": 128, "checkpoint_freq": 512, "eval_episodes": 4,
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1}})
    cfg["selection_mix"] = {"step": 1, "sine": 1}
    cfg.update(selection_score="geomean", selection_reference="baseline-colocated",
               selection_hold_gain=None)
    validate_config(cfg, "ppo")
    spec = RunSpec(algo="ppo", env_id="TendonArmStep-v1", decisions=256, n_envs=2,
                   out=tmp_path / "run", config=cfg, progress=False)
    train(spec)
    c = read_curve(spec.out / "learning_curve.csv")
    step, sine = np.asarray(c["ratio_step"]), np.asarray(c["ratio_sine"])
    assert len(step) == 2 and not np.allclose(step, sine)
    assert np.allclose(c["eval_score"], np.sqrt(step * sine), rtol=1e-9)


def test_a_curve_from_before_the_score_column_resumes_with_it(tmp_path):
    import csv

    from tendon_gym.agents.learning.curves import read_curve
    from tendon_gym.agents.learning.selection import EvalCheckpointCallback

    out = tmp_path / "old"
    out.mkdir()
    old = ["timesteps", "wall_s", "eval_cost_mean", "eval_cost_sem", "eval_cost_iqm",
           "eval_slack_steps", "eval_terminated", "train_return_mean"]
    with open(out / "learning_curve.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(old)
        w.writerows([[100, 1.0, 900.0, 1, 1, 0, 0, 5], [200, 2.0, 700.0, 1, 1, 0, 0, 6]])
    spec = RunSpec(algo="ppo", env_id="TendonArmStep-v1", out=out,
                   config=default_config("ppo"), progress=False)
    cb = EvalCheckpointCallback(spec, 100, 1, 100)
    assert cb.best == (False, 700.0) and cb.last_eval_at == 200
    curve = read_curve(out / "learning_curve.csv")
    assert list(curve["eval_score"]) == [900.0, 700.0]


def test_a_hold_gain_gate_keeps_the_best_model_that_reaches_it():
    from tendon_gym.agents.learning.curves import best_key

    models = [(0.80, 0.95), (0.90, 0.985), (0.85, 0.975), (0.70, float("nan"))]
    gated = [best_key(s, g, 0.98) for s, g in models]
    assert min(range(4), key=gated.__getitem__) == 3  # no held target: the score decides
    assert min(range(3), key=gated.__getitem__) == 1  # the only one reaching 0.98
    assert min(range(3), key=lambda i: best_key(*models[i], None)) == 0  # no gate
    # while none reaches it, the lowest score of those short of it
    assert min([gated[2], gated[0]]) == gated[0] and gated[0] < best_key(0.9, 0.5, 0.98)


def test_task_hold_gains_are_the_mean_gain_of_each_task_with_holds():
    from types import SimpleNamespace

    from tendon_gym.agents.learning.selection import task_hold_gains

    dt, n = 0.002, 500
    ref = np.where(np.arange(n) < 100, 0.0, 0.4)  # a step held 0.8 s
    eps = [SimpleNamespace(theta=k * ref, reference=ref) for k in (0.95, 0.99)]
    t = np.arange(n) * dt
    eps.append(SimpleNamespace(theta=0.3 * np.sin(t), reference=0.3 * np.sin(t)))  # no hold
    gains = task_hold_gains(eps, ["step", "step", "sine"], dt)
    assert gains == {"step": pytest.approx(0.97)}


def test_a_resumed_run_keeps_the_best_model_that_reaches_its_hold_gain(tmp_path):
    import csv

    from tendon_gym.agents.learning.selection import CURVE_COLUMNS, EvalCheckpointCallback

    out = tmp_path / "run"
    out.mkdir()
    with open(out / "learning_curve.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CURVE_COLUMNS + ["ratio_step", "hold_gain"])
        for n, score, gain in [(100, 0.9, 0.99), (200, 0.7, 0.95), (300, 0.8, 0.985)]:
            w.writerow([n, 5 * n, n / 100, 1, 1, 1, 0, 0, 1, score, score, gain])
    cfg = {**default_config("ppo"), "selection_mix": {"step": 1},
           "selection_hold_gain": 0.98}
    spec = RunSpec(algo="ppo", env_id="TendonArmStep-v1", out=out, config=cfg,
                   progress=False)
    cb = EvalCheckpointCallback(spec, 100, 1, 100)
    assert cb.best == (False, 0.8)
    # the curve's readers (train.py's verdict, time_to_quality.py) name the same model
    import json

    from tendon_gym.agents.learning.curves import best_index, read_curve

    curve = read_curve(out / "learning_curve.csv")
    assert best_index(out, curve) == 1  # no run.json: no gate, the lowest score
    (out / "run.json").write_text(json.dumps({"config": {"selection_hold_gain": 0.98}}))
    assert best_index(out, curve) == 2


def test_resume_takes_the_configs_hyperparameters(tmp_path):
    """A resumed run trains with its (merged) config's hyperparameters, e.g. a fine-tune's
    lower learning rate, not the ones stored in the checkpoint."""
    from tendon_gym.agents.learning.envs import make_train_env
    from tendon_gym.agents.learning.models import build_model
    from tendon_gym.agents.learning.recipes import merge
    from tendon_gym.agents.learning.training import train

    cfg = merge(default_config("ppo"), {
        "eval_freq": 256, "checkpoint_freq": 256, "eval_episodes": 1,
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1,
                            "learning_rate": 3e-4}})
    spec = RunSpec(algo="ppo", env_id="TendonArmStep-v1", decisions=256, n_envs=2,
                   out=tmp_path / "run", config=cfg, progress=False)
    train(spec)
    spec.config = merge(cfg, {"hyperparameters": {"learning_rate": 5e-5, "clip_range": 0.1}})
    venv = make_train_env(spec)
    model, done, _ = build_model(spec, venv, resume=True)
    assert done >= 256
    assert model.lr_schedule(1.0) == pytest.approx(5e-5)
    assert model.clip_range(1.0) == pytest.approx(0.1)
    model.learn(64, reset_num_timesteps=False)
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(5e-5)
    venv.close()


@pytest.mark.parametrize(("change", "message"), [
    ({"action_repeat": 0}, "action_repeat"),
    ({"action_repeat": 2.5}, "action_repeat"),
    ({"residual_at": "torque"}, "residual_at"),
    ({"residual_at": "tension", "sensing": "lqr"}, "no tension set-points"),
    ({"cost_reward": True, "termination_penalty": None}, "needs a termination_penalty"),
    ({"selection_score": "best"}, "selection_score"),
    ({"selection_score": "geometric"}, "selection_score"),
    ({"selection_score": "worst", "selection_mix": None}, "needs a selection_mix"),
    ({"selection_hold_gain": 1.5, "selection_mix": {"step": 1}}, "selection_hold_gain"),
    ({"selection_hold_gain": 0, "selection_mix": {"step": 1}}, "selection_hold_gain"),
    ({"selection_hold_gain": 0.97, "selection_mix": None}, "needs a selection_mix"),
    ({"hold_shaping": {"weight": 100}}, "hold_shaping"),
    ({"hold_shaping": {"weight": -1, "after": 0.3}}, "hold_shaping"),
    ({"hold_shaping": {"weight": 1, "after": 0.3, "cap": 0}}, "hold_shaping"),
    ({"hold_shaping": {"weight": 1, "after": 0.3, "limit": 1}}, "hold_shaping"),
])
def test_validate_config_names_the_problem_of_the_v2_keys(change, message):
    cfg = {**default_config("ppo"), **change}
    with pytest.raises(ValueError, match=message):
        validate_config(cfg, "ppo")


def test_action_repeat_sums_the_rewards_of_the_held_action():
    """``action_repeat: k``: one agent step is k env steps of the same action; its
    reward is their sum, and an episode of k · m steps ends after m agent steps."""
    from tendon_gym.agents.learning.repeat import ActionRepeatVecEnv
    from tendon_gym.agents.learning.sb3_vec import TendonArmSB3VecEnv

    acts = np.random.default_rng(1).uniform(0.0, 0.4, (8, 2, 2)).astype(np.float32)
    plain = TendonArmSB3VecEnv(2, max_episode_steps=12, task="step")
    held = ActionRepeatVecEnv(TendonArmSB3VecEnv(2, max_episode_steps=12, task="step"), 3)
    plain.seed(0)
    held.seed(0)
    plain.reset()
    held.reset()
    for i, a in enumerate(acts):
        rewards = [plain.step(a)[1] for _ in range(3)]
        obs, r, done, infos = held.step(a)
        np.testing.assert_allclose(r, np.sum(rewards, axis=0), rtol=1e-6)
        assert done.all() == (i % 4 == 3)
        if done.all():
            assert "terminal_observation" in infos[0]


def test_repeat_policy_asks_every_k_steps_and_at_each_episode_start():
    from tendon_gym.agents.learning.repeat import RepeatPolicy

    class Counter:
        def __init__(self):
            self.calls = 0

        def predict(self, obs, episode_start=None, deterministic=True):
            self.calls += 1
            return np.full((len(obs), 2), self.calls, dtype=np.float32), None

    inner = Counter()
    pol = RepeatPolicy(inner, 4)
    obs = np.zeros((3, 12), dtype=np.float32)
    out = [pol.predict(obs, episode_start=np.array([i == 0] * 3))[0][0, 0] for i in range(9)]
    assert out == [1, 1, 1, 1, 2, 2, 2, 2, 3]
    pol.predict(obs, episode_start=np.ones(3, dtype=bool))
    assert inner.calls == 4  # a new episode asks at once


def test_a_tension_residual_shifts_the_set_points_and_zero_is_the_base():
    """``residual_at: tension``: a zero correction is the paper's controller itself; a
    flexor correction raises the flexor's set-point, so its voltage, and the tension
    loops carry it out (the flexor's tension rises by about the correction)."""
    from tendon_gym.agents.learning.residual import Residual

    env = gym.make("TendonArmStep-v2")
    obs, _ = env.reset(seed=0)
    base, res = BaselineController(env), Residual(BaselineController(env), 0.1, "tension")
    start = np.ones(1, dtype=bool)
    a0, _ = base.predict(obs[None], episode_start=start)
    a1, _ = res.act(obs[None], np.zeros((1, 2)), episode_start=start)
    np.testing.assert_array_equal(a0, a1)
    a2, _ = Residual(BaselineController(env), 0.1, "tension").act(
        obs[None], np.array([[1.0, 0.0]]), episode_start=start)
    assert a2[0, 0] > a1[0, 0] and a2[0, 1] == a1[0, 1]
    tension = {}
    for corr in (0.0, 1.0):  # held 0.2 s at rest (before the step)
        r = Residual(BaselineController(env), 0.1, "tension")
        o, _ = env.reset(seed=0)
        first = np.ones(1, dtype=bool)
        for _ in range(40):
            a, _ = r.act(o[None], np.array([[corr, corr]]), episode_start=first)
            first = np.zeros(1, dtype=bool)
            o, *_ = env.step(a[0])
        tension[corr] = float(o[6])
    assert tension[1.0] - tension[0.0] == pytest.approx(10.0, abs=2.0)  # 0.1 × 100 N


def test_cost_reward_removes_the_survival_constant():
    from tendon_gym.agents.learning.sb3_vec import TendonArmSB3VecEnv
    from tendon_gym.agents.learning.shaping import CostReward

    a = np.full((2, 2), 0.2, dtype=np.float32)
    plain = TendonArmSB3VecEnv(2, task="step")
    shifted = CostReward(TendonArmSB3VecEnv(2, task="step"), np.array([25.0, 25.0]))
    for v in (plain, shifted):
        v.seed(0)
        v.reset()
    for _ in range(5):
        r0, r1 = plain.step(a)[1], shifted.step(a)[1]
        np.testing.assert_allclose(r1, r0 - 25.0, rtol=1e-6)
        assert (r1 <= 0).all()


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_a_resumed_run_is_the_run_it_continues_bit_for_bit(algo, tmp_path):
    """Stopped (here by an exception from an evaluation, as a signal stops it) and resumed
    from its last checkpoint, a run ends with the same weights, normaliser and learning
    curve as the same run uninterrupted."""
    import torch
    from tendon_gym.agents.learning.curves import read_curve
    from tendon_gym.agents.learning.recipes import merge, recipe_config
    from tendon_gym.agents.learning.training import Interrupted, train

    recipe = "ppo_residual" if algo == "ppo" else "sac"
    hp = ({"n_steps": 16, "batch_size": 64, "n_epochs": 2} if algo == "ppo" else
          {"learning_starts": 64, "buffer_size": 5000, "batch_size": 32})
    cfg = merge(recipe_config(recipe), {"eval_freq": 256, "eval_episodes": 4,
                                        "checkpoint_freq": 128, "hyperparameters": hp})

    def spec(name: str) -> RunSpec:
        return RunSpec(algo=algo, decisions=1024, n_envs=4, seed=3, out=tmp_path / name,
                       config=cfg, residual=True, residual_scale=0.3,
                       env_kwargs=cfg["env_kwargs"], progress=False)

    def stop_at_half(decisions: int, cost: float) -> None:
        if decisions >= 512:
            raise KeyboardInterrupt

    train(spec("whole"))
    with pytest.raises(Interrupted) as stopped:
        train(spec("parts"), on_eval=stop_at_half)
    assert 0 < stopped.value.decisions < 1024
    train(spec("parts"), resume=True)
    from tendon_gym.agents.learning.policies import _algo_class

    a = _algo_class(algo).load(tmp_path / "whole" / "model.zip", device="cpu")
    b = _algo_class(algo).load(tmp_path / "parts" / "model.zip", device="cpu")
    for (k, x), (_, y) in zip(a.policy.state_dict().items(), b.policy.state_dict().items(),
                              strict=True):
        assert torch.equal(x, y), k
    ca, cb = (read_curve(tmp_path / n / "learning_curve.csv") for n in ("whole", "parts"))
    assert np.array_equal(ca["eval_cost_mean"], cb["eval_cost_mean"])


def test_a_model_with_a_preview_refuses_an_env_without_it_and_evaluates_with_it(tmp_path):
    from tendon_gym.agents.evaluation.compare import common_preview
    from tendon_gym.agents.learning.policies import load_policy
    from tendon_gym.agents.learning.recipes import merge
    from tendon_gym.agents.learning.training import train

    preview = {"preview_points": 3, "preview_spacing": 0.02}
    cfg = merge(default_config("ppo"), {
        "eval_freq": 128, "checkpoint_freq": 128, "eval_episodes": 1, "task_mix": None,
        "task_weights": None, "selection_mix": None, "selection_score": None,
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1}})
    spec = RunSpec(algo="ppo", decisions=128, n_envs=2, out=tmp_path / "run", config=cfg,
                   env_kwargs={"task": {"kind": "moves", **preview}}, progress=False)
    train(spec)
    with pytest.raises(ValueError, match="preview_points = 3"):
        load_policy(str(spec.out), gym.make("TendonArm-v2"))
    env = gym.make("TendonArm-v2", task={"kind": "moves", **preview})
    obs, _ = env.reset(seed=0)
    action, _ = load_policy(str(spec.out), env).predict(obs)
    assert np.asarray(action).shape == (2,)
    assert common_preview([str(spec.out), "lqr"]) == preview  # the comparison's preview


def test_a_stop_asked_in_the_last_rollout_is_not_lost(tmp_path):
    """A Ctrl-C during the last rollout of a run (after which no rollout starts, where a
    stop is taken) still stops it: ``train`` raises Interrupted with a checkpoint, as for
    a Ctrl-C earlier, so a tool that trains (the demo) stops there too."""
    import os
    import signal

    from tendon_gym.agents.learning.recipes import merge, recipe_config
    from tendon_gym.agents.learning.training import Interrupted, train

    cfg = merge(recipe_config("ppo_residual"), {
        "eval_freq": 128, "eval_episodes": 4, "checkpoint_freq": 10**6,
        "hyperparameters": {"n_steps": 32, "batch_size": 64, "n_epochs": 1}})

    def ctrl_c_at_the_end(decisions: int, cost: float) -> None:
        if decisions >= 256:  # the evaluation inside the last rollout's last step
            os.kill(os.getpid(), signal.SIGINT)

    spec = RunSpec(algo="ppo", decisions=256, n_envs=4, seed=0, out=tmp_path / "run",
                   config=cfg, residual=True, residual_scale=0.3,
                   env_kwargs=cfg["env_kwargs"], progress=False)
    with pytest.raises(Interrupted) as stopped:
        train(spec, on_eval=ctrl_c_at_the_end)
    assert stopped.value.checkpoint is not None and stopped.value.checkpoint.exists()
    assert stopped.value.decisions == 256


def test_a_runs_manifest_lists_only_files_that_exist(tmp_path):
    """Checkpoints are staged and moved in whole: the manifest names the files where they
    end up, never the staged ones that are gone."""
    import json

    from tendon_gym.agents.learning.recipes import merge, recipe_config
    from tendon_gym.agents.learning.training import train

    cfg = merge(recipe_config("ppo_residual"), {
        "eval_freq": 128, "eval_episodes": 4, "checkpoint_freq": 128,
        "hyperparameters": {"n_steps": 32, "batch_size": 64, "n_epochs": 1}})
    out = tmp_path / "run"
    train(RunSpec(algo="ppo", decisions=384, n_envs=4, seed=0, out=out, config=cfg,
                  residual=True, residual_scale=0.3, env_kwargs=cfg["env_kwargs"],
                  progress=False))
    files = json.loads((out / "manifest.json").read_text())["files"]
    assert "checkpoints/latest.zip" in files
    assert [f for f in files if not (out / f).exists()] == []


def test_a_budget_is_trained_and_counted_in_whole_rollouts(tmp_path, capsys):
    """SB3 collects whole rollouts: a budget between two is trained as the next one, said
    at the start and counted so (run.json's trained_decisions, the progress, the curve,
    the verdict), and the last evaluation is not recorded twice."""
    import json

    from tendon_gym.agents.learning.cli import verdict
    from tendon_gym.agents.learning.curves import read_curve
    from tendon_gym.agents.learning.recipes import merge, recipe_config
    from tendon_gym.agents.learning.training import train

    cfg = merge(recipe_config("ppo_residual"), {
        "eval_freq": 128, "eval_episodes": 4, "checkpoint_freq": 10**6,
        "hyperparameters": {"n_steps": 32, "batch_size": 64, "n_epochs": 1}})
    out = tmp_path / "run"
    train(RunSpec(algo="ppo", decisions=300, n_envs=4, seed=0, out=out, config=cfg,
                  residual=True, residual_scale=0.3, env_kwargs=cfg["env_kwargs"],
                  progress=False))
    assert "300 decisions are trained as 384: whole rollouts of 128" in capsys.readouterr().err
    meta = json.loads((out / "run.json").read_text())
    assert (meta["decisions"], meta["trained_decisions"]) == (300, 384)
    c = read_curve(out / "learning_curve.csv")
    assert c["decisions"].max() == 384 and len(set(c["decisions"])) == len(c["decisions"])
    at = int(verdict(out).split("best model at ")[1].split()[0])
    assert at <= 384


def test_the_training_page_shows_the_end_of_a_run_as_train_py_prints_it(tmp_path):
    """docs/training.md's sample end of a run has the lines ``train.py`` prints, in its
    words (numbers, paths and the interpreter aside), and the evaluation it proposes is
    outside the run folder."""
    import re
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    page = (root / "docs" / "training.md").read_text()
    sample = page.split("--no-progress`:\n\n", 1)[1].split("\n\n", 1)[0]
    sample = [line.strip() for line in sample.splitlines()]
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("eval_freq: 128\neval_episodes: 4\nhyperparameters: {n_steps: 32, "
                   "batch_size: 64, n_epochs: 1}\n")
    r = subprocess.run([sys.executable, str(root / "train.py"), "--config", "ppo_residual",
                        "--config", str(cfg), "--n-envs", "4", "--decisions", "256",
                        "--out", "runs/ppo_residual_s1", "--no-progress"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    printed = r.stdout.strip().splitlines()[-len(sample):]

    def words(line: str) -> str:
        line = re.sub(r"^\S*python ", "PY ", line)
        line = re.sub(r"\d+(\.\d+)?", "#", line).replace(" (best so far)", "")
        return re.sub(r" +", " ", line)

    assert [words(s) for s in sample] == [words(s) for s in printed]
    assert "--out runs/ppo_residual_s1_eval" in printed[-1]


def test_a_hold_shaping_cap_reaches_the_training_env():
    """``hold_shaping: {..., cap: rad}`` validates and builds a HoldShaping with that cap."""
    from tendon_gym.agents.learning.shaping import HoldShaping

    cfg = {**default_config("ppo"), "normalize": False, "obs_features": None,
           "hold_shaping": {"weight": 5.0, "after": 0.1, "cap": 0.05}}
    validate_config(cfg, "ppo")
    venv = make_train_env(RunSpec(algo="ppo", n_envs=2, seed=0, config=cfg))
    while not isinstance(venv, HoldShaping):
        venv = venv.venv
    assert venv.cap2 == pytest.approx(0.05 ** 2) and venv.k == 5.0
