"""Issue 23, item 1: claims across scenario draws (``evaluate.py --suite-seeds``).

The statistics (:func:`pooled_paired`, :func:`summarize_draws`) on hand-computed cases,
the tables, and the command line: each draw's folder is what a single-seed run of that
seed makes, bit for bit, and the pooled numbers are the hand-pooled ones."""

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from balance_env.benchmark import cli
from balance_env.benchmark.report import draws_label, pooled_comparison_table, pooled_report
from balance_env.benchmark.stats import (
    mcnemar_p,
    paired_difference,
    pooled_paired,
    seed_aggregate,
    summarize,
    summarize_draws,
    wilson_interval,
)
from balance_env.benchmark.suites import DEVELOPMENT_DRAWS, DRAW_SPLITS, REPORTING_DRAWS
from balance_env.errors import BalanceEnvValueError


def _pairs(b: int, c: int, both: int = 0, neither: int = 0) -> tuple[list[bool], list[bool]]:
    """Falls of a controller and the reference: b only the controller, c only the reference."""
    x = [True] * b + [False] * c + [True] * both + [False] * neither
    y = [False] * b + [True] * c + [True] * both + [False] * neither
    return x, y


# --- the fixed split ----------------------------------------------------------------------------

def test_the_fixed_split_of_draws():
    assert DEVELOPMENT_DRAWS == (0, 1, 2, 3, 4) and REPORTING_DRAWS == (100, 101, 102)
    assert not set(DEVELOPMENT_DRAWS) & set(REPORTING_DRAWS)
    assert DRAW_SPLITS == {"development": DEVELOPMENT_DRAWS, "reporting": REPORTING_DRAWS}
    assert cli.parse_suite_seeds("reporting") == [100, 101, 102]
    assert cli.parse_suite_seeds(" development ") == [0, 1, 2, 3, 4]
    assert cli.parse_suite_seeds("100, 7,3") == [100, 7, 3]
    assert draws_label([100, 101, 102]) == "100, 101, 102 (reporting)" and draws_label([0, 1]) == "0, 1"


# --- pooled_paired ------------------------------------------------------------------------------

def test_stratified_mcnemar_is_the_binomial_test_of_the_sums():
    # b = (3, 1, 2), c = (0, 1, 0): Σb = 6 of Σ(b + c) = 7; p = 2 (1 + 7) / 128 = 0.125
    draws = [_pairs(3, 0, both=2, neither=5), _pairs(1, 1, neither=8), _pairs(2, 0, both=1, neither=3)]
    r = pooled_paired([x for x, _ in draws], [y for _, y in draws], resamples=200)
    assert (r["n_draws"], r["n"], r["b"], r["c"]) == (3, 10 + 10 + 6, 6, 1)
    assert r["p"] == pytest.approx(2 * (1 + 7) / 128, rel=1e-12) == mcnemar_p(6, 1)
    assert r["delta"] == pytest.approx((6 - 1) / 26)
    assert [(e["n"], e["b"], e["c"]) for e in r["per_draw"]] == [(10, 3, 0), (10, 1, 1), (6, 2, 0)]
    # the conditional null, enumerated: each of the 7 discordant pairs is b or c with 1/2 in its own stratum
    # (3, 2 and 2 pairs); the outcomes at least as far from 7/2 as Σb = 6
    n_k = (3, 2, 2)
    far = sum(1 for bits in itertools.product((0, 1), repeat=sum(n_k)) if abs(sum(bits) - 3.5) >= 2.5)
    assert far / 2 ** 7 == pytest.approx(r["p"], rel=1e-12)
    # no discordant scenario anywhere: p = 1
    assert pooled_paired([[True, False]] * 2, [[True, False]] * 2, resamples=10)["p"] == 1.0


def test_pooled_delta_and_counts_by_hand_on_draws_of_different_sizes():
    draws = [_pairs(2, 1, both=1, neither=4), _pairs(0, 3, neither=2), _pairs(4, 0)]
    xs, ys = [x for x, _ in draws], [y for _, y in draws]
    r = pooled_paired(xs, ys, resamples=500)
    assert (r["n"], r["b"], r["c"]) == (8 + 5 + 4, 6, 4)
    assert r["delta"] == pytest.approx((6 - 4) / 17)
    for e, x, y in zip(r["per_draw"], xs, ys):
        assert e == paired_difference(x, y, resamples=500, seed=0)
    lo, hi = r["ci95"]
    assert lo <= r["delta"] <= hi


def test_identical_draws_all_falling_alone_give_the_point():
    r = pooled_paired([[True] * 6] * 3, [[False] * 6] * 3)
    assert r["delta"] == 1.0 and r["ci95"] == [1.0, 1.0]
    assert (r["b"], r["c"], r["n"]) == (18, 0, 18) and r["p"] == pytest.approx(2 * 0.5 ** 18)


def test_identical_draws_give_the_stratified_bootstrap_of_their_scenarios():
    # resampling identical draws changes nothing: what is left is the scenarios resampled within each draw
    x, y = _pairs(8, 2, both=3, neither=17)
    r = pooled_paired([x] * 3, [y] * 3, resamples=20_000, seed=1)
    flat = paired_difference(x * 3, y * 3, [k for k in range(3) for _ in x], resamples=20_000, seed=1)
    assert r["delta"] == flat["delta"] == pytest.approx(6 / 30)
    assert r["ci95"] == pytest.approx(flat["ci95"], abs=0.015)


def test_draws_that_disagree_widen_the_interval():
    # draw A: the controller falls alone on every scenario; draw B: never a difference.  Pooled as one draw
    # the 40 scenarios give a narrow interval around 0.5; resampling the draws gives {0, 0.5, 1} with
    # probabilities 1/4, 1/2, 1/4, so the interval is [0, 1]
    a, b = _pairs(20, 0), _pairs(0, 0, neither=20)
    r = pooled_paired([a[0], b[0]], [a[1], b[1]], resamples=4000, seed=0)
    one = pooled_paired([a[0] + b[0]], [a[1] + b[1]], resamples=4000, seed=0)
    assert r["delta"] == one["delta"] == 0.5 and r["ci95"] == [0.0, 1.0]
    assert 0.0 < one["ci95"][0] < 0.5 < one["ci95"][1] < 1.0
    # strata within a draw keep their counts: with the levels as strata, one draw's interval is the point
    strata = [1.0] * 20 + [2.0] * 20
    assert pooled_paired([a[0] + b[0]], [a[1] + b[1]], [strata], resamples=500)["ci95"] == [0.5, 0.5]


def test_pooled_bootstrap_is_reproducible_and_seeded():
    rng = np.random.default_rng(4)
    xs = [rng.random(n) < 0.4 for n in (30, 25, 30)]
    ys = [rng.random(n) < 0.25 for n in (30, 25, 30)]
    strata = [rng.integers(0, 3, n) for n in (30, 25, 30)]
    a = pooled_paired(xs, ys, strata, seed=3)
    assert a == pooled_paired(xs, ys, strata, seed=3)  # bit for bit
    few = [pooled_paired(xs, ys, strata, seed=k, resamples=40) for k in range(6)]
    assert all(f["delta"] == a["delta"] and f["p"] == a["p"] for f in few)
    assert len({tuple(f["ci95"]) for f in few}) > 1
    big = pooled_paired(xs, ys, strata, seed=3, resamples=2500)  # several chunks
    assert big == pooled_paired(xs, ys, strata, seed=3, resamples=2500)


def test_agent_seeds_are_a_third_level():
    ref = [False] * 10
    s0, s1 = [True] * 2 + [False] * 8, [True] * 6 + [False] * 4
    # two draws, two seeds: each seed's pooled Δ, their mean
    r = pooled_paired([[s0, s1], [s0, s1]], [ref, ref], resamples=2000)
    assert r["seeds"] == 2 and r["n"] == 20
    assert [e["delta"] for e in r["per_seed"]] == [0.2, 0.6] and r["delta"] == pytest.approx(0.4)
    assert [(e["b"], e["c"]) for e in r["per_seed"]] == [(4, 0), (12, 0)]
    assert r["per_draw"][0] == seed_aggregate([s0, s1], ref, resamples=2000, seed=0)
    assert r["ci95"][0] < 0.4 < r["ci95"][1] and 0.0 < r["p"] <= 1.0
    # the same seed twice: the seed level adds nothing; seeds that disagree widen the interval
    same = pooled_paired([[s1, s1], [s1, s1]], [ref, ref], resamples=2000)
    assert same["delta"] == pytest.approx(0.6)
    assert same["ci95"][1] - same["ci95"][0] < r["ci95"][1] - r["ci95"][0]
    allfall = pooled_paired([[[True] * 5] * 3] * 2, [[False] * 5] * 2, resamples=300)
    assert allfall["ci95"] == [1.0, 1.0] and allfall["p"] == pytest.approx(1 / 300)
    assert pooled_paired([[s0, s1]] * 2, [ref] * 2, resamples=300) == pooled_paired([[s0, s1]] * 2, [ref] * 2,
                                                                                     resamples=300)


@pytest.mark.parametrize("falls, ref, strata, match", [
    ([[True, False]], [[True]], None, "draw 0: falls must be"),
    ([[True, False], [True]], [[True, False]], None, "same number of draws"),
    ([], [], None, "same number of draws"),
    ([[]], [[]], None, "at least one scenario"),
    ([True, False], [True, False], None, "draw 0: falls must be"),
    ([[[[True]]]], [[True]], None, "draw 0: falls must be"),
    ([[[True, False], [True]]], [[True, False]], None, "rectangular"),
    ([[True, False], [[True, False], [False, False]]], [[True, False]] * 2, None, "same number of seed rows"),
    ([[True, False]], [[True, False]], [[1.0]], "draw 0: strata must give one label per scenario"),
    ([[True, False]], [[True, False]], [[1.0, 2.0], [1.0, 2.0]], "one label list per draw"),
    ("TF", "TF", None, "one entry per draw"),
])
def test_pooled_paired_rejects_bad_shapes(falls, ref, strata, match):
    with pytest.raises(BalanceEnvValueError, match=match):
        pooled_paired(falls, ref, strata, resamples=10)


def test_pooled_paired_rejects_bad_bootstrap_settings():
    with pytest.raises(BalanceEnvValueError, match="resamples"):
        pooled_paired([[True]], [[False]], resamples=0)
    with pytest.raises(BalanceEnvValueError, match="confidence"):
        pooled_paired([[True]], [[False]], confidence=1.5)


# --- summarize_draws and the tables -----------------------------------------------------------

def _recs(h: str, falls: dict[str, list[bool]], levels: list) -> list[dict]:
    return [{"scenario_hash": h, "controller": c, "index": i, "level": levels[i], "pattern": "stand",
             "pushes": [], "fallen": f, "max_com_error": 0.0} for c, fs in falls.items() for i, f in enumerate(fs)]


def _two_draws():
    levels = [1.0] * 4 + [2.0] * 4
    d0 = {"open_loop": [True] * 3 + [False] * 5, "cog_jacobian": [False] * 7 + [True]}
    d1 = {"open_loop": [True] * 6 + [False] * 2, "cog_jacobian": [True] + [False] * 7}
    records = {5: _recs("h5", d0, levels), 9: _recs("h9", d1, levels)}
    return records, {5: "h5", 9: "h9"}, {5: 8, 9: 8}, (d0, d1), levels


def test_summarize_draws_pools_by_hand_and_each_draw_equals_its_summary():
    records, hashes, counts, (d0, d1), levels = _two_draws()
    p = summarize_draws(records, hashes, counts, "open_loop", resamples=2000)
    assert p["draws"] == [5, 9] == p["pooled_draws"] and p["complete"] and p["incomplete"] == {}
    cj = p["controllers"]["cog_jacobian"]
    assert [(r["draw"], r["falls"], r["episodes"]) for r in cj["draws"]] == [(5, 1, 8), (9, 1, 8)]
    assert cj["pooled"] == {"episodes": 16, "falls": 2, "fall_rate": 2 / 16, "ci95": list(wilson_interval(2, 16))}
    q = cj["paired"]["pooled"]
    # b: only cog_jacobian falls (draw 5: index 7); c: only open loop (draw 5: 0-2, draw 9: 1-5)
    assert (q["n"], q["b"], q["c"], q["n_draws"]) == (16, 1, 3 + 5, 2)
    assert q["delta"] == pytest.approx((1 - 8) / 16) and q["p"] == mcnemar_p(1, 8)
    assert q["ci95"][0] <= q["delta"] <= q["ci95"][1] and "ci95" in q
    assert "paired" not in p["controllers"]["open_loop"]
    for k, s in enumerate((5, 9)):  # every draw's paired entry is that draw's own summary's, bit for bit
        own = summarize(records[s], hashes[s], "open_loop", resamples=2000)
        assert cj["paired"]["draws"][k] == {"draw": s, **own["controllers"]["cog_jacobian"]["paired"]["pooled"]}
    assert summarize_draws(records, hashes, counts, "open_loop", resamples=2000) == p
    # the tables: per draw, pooled, the upper end of the interval; the suites x controllers table
    text = pooled_report({"suite": "stand-x", **p}, "stand-x", "out/stand-x")
    assert "pooled over the draws 5, 9" in text and "Incomplete" not in text
    assert "| cog_jacobian | 0.12 (1/8) | 0.12 (1/8) | 0.12 [" in text and f"{q['ci95'][1]:+.3f}" in text
    table = pooled_comparison_table({"stand-x": p, "stand-y": p})
    assert "0.12 (n=16); Δ -0.44 [" in table and "p 0.04" in table and "0.56 (n=16) (ref.)" in table


def test_an_incomplete_draw_is_flagged_and_left_out():
    records, hashes, counts, (d0, _), levels = _two_draws()
    records[9] = [r for r in records[9] if not (r["controller"] == "cog_jacobian" and r["index"] == 6)]
    p = summarize_draws(records, hashes, counts, "open_loop", resamples=500)
    assert not p["complete"] and p["incomplete"] == {"9": {"cog_jacobian": 1}} and p["pooled_draws"] == [5]
    cj = p["controllers"]["cog_jacobian"]
    assert [r["complete"] for r in cj["draws"]] == [True, False] and cj["draws"][1]["episodes"] == 7
    assert cj["pooled"]["episodes"] == 8 and cj["paired"]["pooled"]["n"] == 8
    assert [r["draw"] for r in cj["paired"]["draws"]] == [5]
    assert p["controllers"]["open_loop"]["pooled"]["episodes"] == 8  # the whole draw is left out, for all
    text = pooled_report({"suite": "stand-x", **p}, "stand-x")
    assert "Incomplete draws, left out" in text and "seed 9: cog_jacobian lacks 1 of its 8 scenarios" in text
    assert "(incomplete draws left out)" in pooled_comparison_table({"stand-x": p})
    # a controller with no record at all: every draw incomplete, nothing pooled, nothing paired
    none = summarize_draws(records, hashes, counts, "open_loop", controllers=["open_loop", "ppo:x"])
    assert none["pooled_draws"] == [] and "reference" not in none
    assert none["controllers"]["ppo:x"]["pooled"]["fall_rate"] is None
    assert "– (n=0)" in pooled_report({"suite": "s", **none}, "s")


def test_summarize_draws_refuses_what_it_cannot_pool():
    records, hashes, counts, _, _ = _two_draws()
    with pytest.raises(BalanceEnvValueError, match="another scenario list"):
        summarize_draws(records, {5: "h5", 9: "h5"}, counts)
    with pytest.raises(BalanceEnvValueError, match="counted twice"):
        summarize_draws({**records, 5: records[5] + records[5][:1]}, hashes, counts)
    with pytest.raises(BalanceEnvValueError, match="not in the draw's list"):
        summarize_draws(records, hashes, {5: 8, 9: 4})
    with pytest.raises(BalanceEnvValueError, match="same draws"):
        summarize_draws(records, {5: "h5"}, counts)
    with pytest.raises(BalanceEnvValueError, match="at least one draw"):
        summarize_draws({}, {}, {})
    env = [{**records[5][0], "critical_impulse": 1.0}]
    with pytest.raises(BalanceEnvValueError, match="envelope"):
        summarize_draws({5: env}, {5: "h5"}, {5: 8})


def test_summarize_draws_pools_the_seeds_of_a_configuration():
    levels = [None] * 6
    recs = {}
    for s in (0, 1):
        falls = {"open_loop": [True] * 4 + [False] * 2, "ppo:x_seed0": [True] + [False] * 5,
                 "ppo:x_seed1": [True] * 2 + [False] * 4}
        recs[s] = _recs(f"h{s}", falls, levels)
    p = summarize_draws(recs, {0: "h0", 1: "h1"}, {0: 6, 1: 6}, "open_loop", resamples=500)
    g = p["seed_groups"]["ppo:x"]
    assert g["members"] == ["ppo:x_seed0", "ppo:x_seed1"] and g["pooled"]["seeds"] == 2
    assert g["pooled"]["delta"] == pytest.approx((-3 / 6 - 2 / 6) / 2)
    assert [e["draw"] for e in g["draws"]] == [0, 1]
    assert "ppo:x (2 seeds, mean)" in pooled_report({"suite": "s", **p}, "s")
    assert "ppo:x (seeds)" in pooled_comparison_table({"s": p})


# --- the command line -------------------------------------------------------------------------

ARGS = ["--suite", "stand-model-error", "--episodes", "2", "--controllers", "open_loop,cog_jacobian",
        "--reference", "open_loop", "--no-plots", "--quiet", "--workers", "1"]
SUITE = "stand-model-error"


def _run(capsys, *args):
    rc = cli.main([*ARGS, *args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _lines(folder: Path) -> list[str]:
    return sorted((folder / "episodes.jsonl").read_text().splitlines())


def _summary(folder: Path) -> dict:
    s = json.loads((folder / "summary.json").read_text())
    s.pop("wall_s")
    return s


def test_suite_seeds_run_each_draw_as_its_single_seed_run_and_pool_them(capsys, tmp_path):
    out = tmp_path / "draws"
    rc, text, err = _run(capsys, "--suite-seeds", "0,1", "--out", str(out))
    assert rc == 0, err
    base = out / SUITE
    assert sorted(p.name for p in base.iterdir()) == ["pooled.json", "pooled.md", "seed-0", "seed-1"]
    assert not (out / "pooled.md").exists() and not (out / "comparison.md").exists()  # one suite
    for s, single_args in ((0, ()), (1, ("--seed", "1"))):  # seed 0: the default run (make evaluate's layout)
        single = tmp_path / f"single{s}"
        assert _run(capsys, "--out", str(single), *single_args)[0] == 0
        assert sorted(p.name for p in (single / SUITE).iterdir()) == ["episodes.jsonl", "manifest.json",
                                                                      "summary.json", "summary.md"]
        draw = base / f"seed-{s}"
        assert json.loads((draw / "manifest.json").read_text()) == json.loads(
            (single / SUITE / "manifest.json").read_text())
        assert _lines(draw) == _lines(single / SUITE)  # every record's metrics, bit for bit
        assert _summary(draw) == _summary(single / SUITE)
    # the pooled numbers, by hand from the draws' records
    pooled = json.loads((base / "pooled.json").read_text())
    assert pooled["draws"] == [0, 1] and pooled["complete"] and pooled["reference"] == "open_loop"
    recs = {s: [json.loads(x) for x in _lines(base / f"seed-{s}")] for s in (0, 1)}
    fall = {(s, r["controller"], r["index"]): r["fallen"] for s in recs for r in recs[s]}
    for c in ("open_loop", "cog_jacobian"):
        e = pooled["controllers"][c]
        falls = [sum(fall[(s, c, i)] for i in range(2)) for s in (0, 1)]
        assert [r["falls"] for r in e["draws"]] == falls and [r["episodes"] for r in e["draws"]] == [2, 2]
        assert e["pooled"]["falls"] == sum(falls) and e["pooled"]["episodes"] == 4
        assert e["pooled"]["fall_rate"] == sum(falls) / 4
        assert e["pooled"]["ci95"] == list(wilson_interval(sum(falls), 4))
    b = sum(fall[(s, "cog_jacobian", i)] and not fall[(s, "open_loop", i)] for s in (0, 1) for i in range(2))
    c = sum(fall[(s, "open_loop", i)] and not fall[(s, "cog_jacobian", i)] for s in (0, 1) for i in range(2))
    q = pooled["controllers"]["cog_jacobian"]["paired"]["pooled"]
    assert (q["n"], q["b"], q["c"]) == (4, b, c) and q["delta"] == (b - c) / 4 and q["p"] == mcnemar_p(b, c)
    assert len(q["ci95"]) == 2 and q["ci95"][0] <= q["delta"] <= q["ci95"][1]
    for k, s in enumerate((0, 1)):
        own = _summary(base / f"seed-{s}")["controllers"]["cog_jacobian"]["paired"]["pooled"]
        assert pooled["controllers"]["cog_jacobian"]["paired"]["draws"][k] == {"draw": s, **own}
    md = (base / "pooled.md").read_text()
    assert md.startswith(f"### {SUITE}, pooled over the draws 0, 1") and md in text  # also printed
    # rerun: refused without --resume, nothing changed; with --resume nothing is rerun and the same pooled
    before = (base / "pooled.json").read_bytes()
    rc, _, err = _run(capsys, "--suite-seeds", "0,1", "--out", str(out))
    assert rc == 2 and "already holds results" in err and "seed-0" in err
    assert _run(capsys, "--suite-seeds", "0,1", "--out", str(out), "--resume")[0] == 0
    assert (base / "pooled.json").read_bytes() == before
    # resume per draw: draw 1 lost its last two episodes (and the torn half of a line)
    ep = base / "seed-1" / "episodes.jsonl"
    lines = ep.read_text().splitlines(keepends=True)
    ep.write_text("".join(lines[:2]) + lines[2][:15])
    assert _run(capsys, "--suite-seeds", "0,1", "--out", str(out), "--resume")[0] == 0
    assert _lines(base / "seed-1") == _lines(tmp_path / "single1" / SUITE)
    assert (base / "pooled.json").read_bytes() == before


@pytest.mark.parametrize("extra, message", [
    (["--suite-seeds", "0,0"], "suite seed 0 is given twice"),
    (["--suite-seeds", "development,3"], "suite seed 3 is given twice"),
    (["--suite-seeds", "1,-2"], "-2 is negative"),
    (["--suite-seeds", "0,1.5"], "'1.5' is not a non-negative integer"),
    (["--suite-seeds", "0,ten"], "'ten' is not a non-negative integer"),
    (["--suite-seeds", "0,,1"], "has an empty item"),
    (["--suite-seeds", " "], "--suite-seeds is empty"),
    (["--seed", "3", "--suite-seeds", "0,1"], "--seed 3 and --suite-seeds 0,1 exclude each other"),
    (["--seed", "0", "--suite-seeds", "reporting"], "exclude each other"),
    (["--seed", "-1"], "--seed must be >= 0"),
    (["--suite", "envelope", "--suite-seeds", "0,1"], "envelope suite's scenarios do not depend on the seed"),
])
def test_suite_seeds_input_errors(capsys, tmp_path, extra, message):
    rc, out, err = _run(capsys, "--out", str(tmp_path / "o"), *extra)
    assert rc == 2 and message in err, err
    assert not (tmp_path / "o").exists()


def test_every_draw_folder_is_checked_before_anything_is_written(capsys, tmp_path):
    bad = tmp_path / SUITE / "seed-1"
    bad.mkdir(parents=True)
    (bad / "episodes.jsonl").write_text('{"x": 1}\n')
    rc, _, err = _run(capsys, "--suite-seeds", "0,1", "--out", str(tmp_path))
    assert rc == 2 and str(bad / "episodes.jsonl") in err
    assert sorted(p.name for p in (tmp_path / SUITE).iterdir()) == ["seed-1"]  # seed-0 not started
    # a single-seed run's folder is not mixed with draws
    single = tmp_path / "single" / SUITE
    single.mkdir(parents=True)
    (single / "manifest.json").write_text("{}")
    rc, _, err = _run(capsys, "--suite-seeds", "0,1", "--out", str(tmp_path / "single"), "--resume")
    assert rc == 2 and "holds a single-seed run" in err
    assert sorted(p.name for p in single.iterdir()) == ["manifest.json"]


def test_draw_folders_are_named_by_suite_seed():
    assert cli.draw_folder("results/reporting", "walk-soft-servo", 101) == Path(
        "results/reporting/walk-soft-servo/seed-101")
