"""Paired statistics of the benchmark: McNemar's exact test and the paired bootstrap."""

import numpy as np
import pytest

from balance_env.benchmark.stats import mcnemar_p, paired_difference, summarize, wilson_interval
from balance_env.errors import BalanceEnvValueError


def test_mcnemar_hand_computed():
    assert mcnemar_p(7, 0) == pytest.approx(2 * 0.5 ** 7, rel=1e-12)
    assert mcnemar_p(0, 7) == pytest.approx(2 * 0.5 ** 7, rel=1e-12)
    # b=3, c=1: 2 * P(X <= 1 | n=4) = 2 * (1 + 4) / 16
    assert mcnemar_p(3, 1) == pytest.approx(0.625, rel=1e-12)
    # b=10, c=2: 2 * (1 + 12 + 66) / 4096
    assert mcnemar_p(10, 2) == pytest.approx(2 * 79 / 4096, rel=1e-12)
    assert mcnemar_p(4, 4) == 1.0
    assert mcnemar_p(0, 0) == 1.0
    with pytest.raises(BalanceEnvValueError, match="b=-1"):
        mcnemar_p(-1, 2)


def test_paired_counts_only_discordant_scenarios():
    # 7 scenarios where only the controller falls, 5 where both fall, 8 where neither does
    x = [True] * 7 + [True] * 5 + [False] * 8
    y = [False] * 7 + [True] * 5 + [False] * 8
    r = paired_difference(x, y)
    assert (r["n"], r["b"], r["c"]) == (20, 7, 0)
    assert r["p"] == pytest.approx(2 * 0.5 ** 7, rel=1e-12)
    assert r["delta"] == pytest.approx(7 / 20)
    lo, hi = r["ci95"]
    assert 0.0 < lo < 7 / 20 < hi <= 1.0


def test_identical_scenarios_give_no_difference():
    x = [True, False, False, True, False] * 4
    r = paired_difference(x, list(x))
    assert r["delta"] == 0.0 and r["p"] == 1.0 and r["ci95"] == [0.0, 0.0]
    assert (r["b"], r["c"]) == (0, 0)


def test_all_discordant_one_way_interval_is_the_point():
    r = paired_difference([True] * 8, [False] * 8)
    assert r["ci95"] == [1.0, 1.0] and r["delta"] == 1.0
    assert r["p"] == pytest.approx(2 * 0.5 ** 8)


def test_bootstrap_reproducible_bit_for_bit_and_seeded():
    rng = np.random.default_rng(3)
    x, y = rng.random(60) < 0.4, rng.random(60) < 0.2
    a = paired_difference(x, y, seed=5)
    b = paired_difference(x, y, seed=5)
    assert a == b
    few = [paired_difference(x, y, seed=k, resamples=40) for k in range(5, 15)]
    assert all(c["delta"] == a["delta"] and c["p"] == a["p"] for c in few)
    # the seed is used: with 40 resamples the tails vary from seed to seed
    assert len({tuple(c["ci95"]) for c in few}) > 1


def test_bootstrap_interval_matches_the_normal_approximation():
    # 30 of 100 scenarios +1, 10 of them -1: delta 0.2, sd of d = sqrt(0.4 - 0.04)
    d = np.array([1] * 30 + [-1] * 10 + [0] * 60)
    x, y = d == 1, d == -1
    r = paired_difference(x, y, resamples=20_000)
    half = 1.96 * np.sqrt(0.4 - 0.2 ** 2) / np.sqrt(100)
    assert r["ci95"][0] == pytest.approx(0.2 - half, abs=0.02)
    assert r["ci95"][1] == pytest.approx(0.2 + half, abs=0.02)


def test_stratified_bootstrap_keeps_each_levels_count():
    # level 1: the controller always falls alone; level 2: never a difference.  Resampling within levels
    # fixes the pooled difference at exactly 0.5; resampling the pooled scenarios would not.
    x = [True] * 10 + [False] * 10
    y = [False] * 20
    strata = [1.0] * 10 + [2.0] * 10
    assert paired_difference(x, y, strata)["ci95"] == [0.5, 0.5]
    lo, hi = paired_difference(x, y)["ci95"]
    assert lo < 0.5 < hi


def test_paired_difference_rejects_bad_input():
    with pytest.raises(BalanceEnvValueError, match="one length"):
        paired_difference([True, False], [True])
    with pytest.raises(BalanceEnvValueError, match="resamples"):
        paired_difference([True], [False], resamples=0)
    with pytest.raises(BalanceEnvValueError, match="one label per scenario"):
        paired_difference([True, False], [True, True], strata=[1.0])


def _records(falls: dict[str, list[bool]], levels: list[float]) -> list[dict]:
    return [{"scenario_hash": "h", "controller": c, "index": i, "level": levels[i], "pushes": [],
             "fallen": f, "max_com_error": 0.0} for c, fs in falls.items() for i, f in enumerate(fs)]


def test_summarize_pairs_every_controller_with_the_reference():
    levels = [0.5] * 10 + [1.0] * 10
    falls = {"cog_jacobian": [False] * 10 + [True] * 2 + [False] * 8,
             "open_loop": [False] * 10 + [True] * 10}
    s = summarize(_records(falls, levels), "h")
    assert s["reference"] == "cog_jacobian"
    assert "paired" not in s["controllers"]["cog_jacobian"]
    p = s["controllers"]["open_loop"]["paired"]
    assert [row["level"] for row in p["levels"]] == [0.5, 1.0]
    assert (p["levels"][1]["b"], p["levels"][1]["c"]) == (8, 0)
    assert p["levels"][1]["p"] == pytest.approx(2 * 0.5 ** 8)
    assert p["levels"][0]["p"] == 1.0 and p["levels"][0]["delta"] == 0.0
    assert p["pooled"]["delta"] == pytest.approx(8 / 20) and p["pooled"]["n"] == 20
    pooled = s["controllers"]["open_loop"]["pooled"]
    assert pooled["falls"] == 10 and pooled["ci95"] == list(wilson_interval(10, 20))
    assert summarize(_records(falls, levels), "h") == s  # bit for bit
    other = summarize(_records(falls, levels), "h", reference="open_loop")
    assert other["controllers"]["cog_jacobian"]["paired"]["pooled"]["c"] == 8
    assert "paired" not in summarize(_records({"open_loop": falls["open_loop"]}, levels), "h")["controllers"][
        "open_loop"]


def test_seed_aggregate_mean_interval_and_p():
    from balance_env.benchmark.stats import seed_aggregate
    ref = np.array([True] * 20 + [False] * 20)
    # three seeds, each survives 10, 12, 14 of the reference's 20 falls and adds 0, 1, 0 falls
    seeds = []
    for k, extra in ((10, 0), (12, 1), (14, 0)):
        x = ref.copy()
        x[:k] = False
        x[20:20 + extra] = True
        seeds.append(x)
    out = seed_aggregate(seeds, ref, resamples=2000, seed=0)
    assert out["seeds"] == 3 and out["n"] == 40
    assert out["per_seed"][0] == {"delta": -10 / 40, "b": 0, "c": 10, "p": pytest.approx(2 * 0.5 ** 10)}
    assert out["delta"] == pytest.approx(np.mean([-10 / 40, -11 / 40, -14 / 40]))
    lo, hi = out["ci95"]
    assert lo < out["delta"] < hi < 0 and out["p"] == pytest.approx(1 / 2000)
    assert seed_aggregate(seeds, ref, resamples=2000, seed=0) == out  # seeded: reproducible
    # seeds that disagree (one much better, one much worse) leave zero inside the interval
    worse = ref.copy()
    worse[20:34] = True
    mixed = seed_aggregate([seeds[2], worse, ref.copy()], ref, resamples=2000, seed=0)
    assert mixed["ci95"][0] < 0 < mixed["ci95"][1] and mixed["p"] > 0.05


def test_seed_aggregate_rejects_bad_shapes():
    from balance_env.benchmark.stats import seed_aggregate
    with pytest.raises(BalanceEnvValueError, match="falls_by_seed must be"):
        seed_aggregate([True, False], [True, False])
    with pytest.raises(BalanceEnvValueError, match="falls_by_seed must be"):
        seed_aggregate([[True, False]], [True, False, True])


def test_summaries_aggregate_the_seeds_of_a_configuration():
    from balance_env.benchmark.stats import seed_groups, summarize
    assert seed_groups(["a_seed0", "a_seed1", "a_seed10", "b_seed0", "cog_jacobian"]) == {
        "a": ["a_seed0", "a_seed1", "a_seed10"]}
    sweep = ["ppo:runs/wjo/seed_1/final_model.zip", "ppo:runs/wjo/seed_0/final_model.zip", "ppo:runs/wjo/seed_2"]
    assert seed_groups(sweep) == {"ppo:runs/wjo": [sweep[1], sweep[0], sweep[2]]}
    recs = []
    for i in range(6):
        recs.append({"controller": "cog_jacobian", "index": i, "fallen": i < 4, "level": 1.0,
                     "scenario_hash": "h", "pushes": [], "max_com_error": 0.0})
        for k in range(2):
            recs.append({"controller": f"ppo:x_seed{k}", "index": i, "fallen": i < 1 + k, "level": 1.0,
                         "scenario_hash": "h", "pushes": [], "max_com_error": 0.0})
    out = summarize(recs, "h", resamples=500)
    g = out["seed_groups"]["ppo:x"]
    assert g["members"] == ["ppo:x_seed0", "ppo:x_seed1"] and g["delta"] == pytest.approx((-3 / 6 - 2 / 6) / 2)


def test_seed_groups_reach_the_tables():
    from balance_env.benchmark.report import comparison_table, markdown_table
    from balance_env.benchmark.stats import summarize
    recs = []
    for i in range(6):
        recs.append({"controller": "cog_jacobian", "index": i, "fallen": i < 4, "level": None,
                     "scenario_hash": "h", "pushes": [], "max_com_error": 0.0})
        for k in range(3):
            recs.append({"controller": f"ppo:x_seed{k}", "index": i, "fallen": i < 1, "level": None,
                         "scenario_hash": "h", "pushes": [], "max_com_error": 0.0})
    summary = summarize(recs, "h", resamples=200)
    table = markdown_table(summary, "walk-model-error")
    assert "ppo:x (3 seeds, mean) | 0.17 (n=6 × 3) | -0.50" in table
    assert "ppo:x (seeds)" in comparison_table({"walk-model-error": summary})
