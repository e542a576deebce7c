"""Discrete Bayes filter against posteriors worked out by hand.

Every expected number below is derived in the comments next to it, with the
filter equations

    predict:  pbar_i = sum_j T[i, j] p_j          (T column-stochastic)
    update:   eta    = sum_i L_i pbar_i,   p'_i = L_i pbar_i / eta

so a reader can redo the arithmetic. Fractions compare exactly; the float runs
compare to 1e-12.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest

from estimation.beliefs import Categorical
from estimation.discrete import (
    SPRT,
    AveragedPosteriorDecision,
    ControlledTransition,
    DiscreteBayesFilter,
    LastPosteriorDecision,
    LikelihoodTable,
    LogDiscreteBayesFilter,
    MarkovTransition,
    averaged_posterior_decision,
    last_posterior_decision,
    sprt_decision,
)
from estimation.errors import ZeroEvidenceError

DOOR = ("open", "closed")


def door_models(exact: bool) -> tuple[Categorical, ControlledTransition, LikelihoodTable]:
    """Thrun, Burgard, Fox, Probabilistic Robotics (2005), sec. 2.4.2.

    Columns of T are the previous state (open, closed):
      push:       P(open | push, open) = 1,   P(open | push, closed) = 0.8
      do nothing: identity
    Sensor: P(z=open | open) = 0.6, P(z=open | closed) = 0.2.
    """
    v = F if exact else (lambda a, b=1: a / b)
    prior = Categorical([v(1, 2), v(1, 2)], DOOR)
    trans = ControlledTransition(
        {
            "push": [[v(1), v(4, 5)], [v(0), v(1, 5)]],
            "nothing": [[v(1), v(0)], [v(0), v(1)]],
        },
        DOOR,
    )
    sensor = LikelihoodTable(
        {"open": [v(3, 5), v(1, 5)], "closed": [v(2, 5), v(4, 5)]}, DOOR
    )
    return prior, trans, sensor


def test_door_example_exact_fractions() -> None:
    f = DiscreteBayesFilter(*door_models(exact=True))
    # Step 1, u = do nothing: pbar = I (1/2, 1/2) = (1/2, 1/2).
    # z = open: L = (3/5, 1/5); product = (3/10, 1/10); eta = 4/10 = 2/5;
    # posterior = (3/10 / 2/5, 1/10 / 2/5) = (3/4, 1/4).
    r1 = f.step("nothing", "open")
    assert r1.predicted.probs.tolist() == [F(1, 2), F(1, 2)]
    assert r1.evidence == F(2, 5)
    assert r1.posterior["open"] == F(3, 4)
    assert r1.posterior["closed"] == F(1, 4)
    # Step 2, u = push: pbar_open = 1 * 3/4 + 4/5 * 1/4 = 3/4 + 1/5 = 19/20 (= 0.95),
    #                   pbar_closed = 0 * 3/4 + 1/5 * 1/4 = 1/20.
    # z = open: product = (3/5 * 19/20, 1/5 * 1/20) = (57/100, 1/100); eta = 58/100;
    # posterior = (57/58, 1/58).
    r2 = f.step("push", "open")
    assert r2.predicted["open"] == F(19, 20)
    assert r2.evidence == F(58, 100)
    assert r2.posterior["open"] == F(57, 58)
    assert r2.posterior["closed"] == F(1, 58)
    assert all(isinstance(p, F) for r in (r1, r2) for p in (*r.predicted.probs, *r.posterior.probs))
    assert isinstance(r2.evidence, F)
    assert f.belief == r2.posterior
    assert f.history == (r1, r2)


@pytest.mark.parametrize("cls", [DiscreteBayesFilter, LogDiscreteBayesFilter])
def test_door_example_floats(cls: type) -> None:
    f = cls(*door_models(exact=False))
    r1 = f.step("nothing", "open")
    assert r1.posterior["open"] == pytest.approx(0.75, abs=1e-12)
    r2 = f.step("push", "open")
    assert r2.predicted["open"] == pytest.approx(0.95, abs=1e-12)
    assert r2.posterior["open"] == pytest.approx(57 / 58, abs=1e-12)
    assert r2.evidence == pytest.approx(0.58, abs=1e-12)
    # log P(z1, z2 | u1, u2) = log(2/5) + log(58/100)
    assert f.log_marginal_likelihood == pytest.approx(np.log(0.4) + np.log(0.58), abs=1e-12)


def test_door_predict_and_update_as_separate_calls() -> None:
    f = DiscreteBayesFilter(*door_models(exact=True))
    f.update("open")  # static step: (3/10, 1/10) / (2/5) = (3/4, 1/4)
    assert f.predict("push")["open"] == F(19, 20)
    assert f.update("open")["open"] == F(57, 58)
    assert [r.predicted_step for r in f.history] == [False, True, False]


def test_explain_shows_every_number_of_the_derivation() -> None:
    f = DiscreteBayesFilter(*door_models(exact=True))
    f.step("nothing", "open")
    text = f.step("push", "open").explain()
    lines = text.splitlines()
    assert lines[0] == "step: predict u='push'; update z='open'"
    assert lines[1].split() == ["state", "prior", "predicted", "likelihood", "product", "posterior"]
    assert lines[2].split() == ["open", "3/4", "19/20", "3/5", "57/100", "57/58"]
    assert lines[3].split() == ["closed", "1/4", "1/20", "1/5", "1/100", "1/58"]
    assert "eta = sum(product) = 29/50" in lines[4]


def test_three_state_case() -> None:
    labels = ("A", "B", "C")
    # Columns are the previous state: from A stay 1/2 or go to B 1/2; from B
    # stay 1/2 or go to C 1/2; from C go to A 1/2 or stay 1/2.
    t = MarkovTransition(
        [[F(1, 2), 0, F(1, 2)], [F(1, 2), F(1, 2), 0], [0, F(1, 2), F(1, 2)]], labels
    )
    sensor = LikelihoodTable(
        {"ping": [F(1, 2), F(1, 4), F(1, 8)], "quiet": [F(1, 2), F(3, 4), F(7, 8)]}, labels
    )
    f = DiscreteBayesFilter(Categorical([F(1, 2), F(1, 3), F(1, 6)], labels), t, sensor)
    r = f.step(None, "ping")
    # pbar_A = 1/2*1/2 + 0*1/3 + 1/2*1/6 = 1/4 + 1/12 = 1/3
    # pbar_B = 1/2*1/2 + 1/2*1/3 + 0*1/6 = 1/4 + 1/6 = 5/12
    # pbar_C = 0*1/2 + 1/2*1/3 + 1/2*1/6 = 1/6 + 1/12 = 1/4
    assert r.predicted.probs.tolist() == [F(1, 3), F(5, 12), F(1, 4)]
    # product = (1/3*1/2, 5/12*1/4, 1/4*1/8) = (16/96, 10/96, 3/96); eta = 29/96
    assert r.product.tolist() == [F(16, 96), F(10, 96), F(3, 96)]
    assert r.evidence == F(29, 96)
    assert r.posterior.probs.tolist() == [F(16, 29), F(10, 29), F(3, 29)]


def test_measurement_with_zero_likelihood_in_one_state() -> None:
    labels = ("A", "B", "C")
    # "beep" is impossible in A; "only_a" is possible only in A (non-exhaustive rows).
    sensor = LikelihoodTable(
        {"beep": [0, F(1, 2), F(1, 4)], "only_a": [1, 0, 0]}, labels, exhaustive=False
    )
    f = DiscreteBayesFilter(Categorical.uniform(labels, exact=True), None, sensor)
    f.update("beep")
    r = f.history[-1]
    # product = (0 * 1/3, 1/2 * 1/3, 1/4 * 1/3) = (0, 1/6, 1/12); eta = 3/12 = 1/4
    # posterior = (0, 2/3, 1/3): state A is ruled out.
    assert r.evidence == F(1, 4)
    assert r.posterior.probs.tolist() == [0, F(2, 3), F(1, 3)]
    # Now "only_a" has eta = 1*0 + 0*2/3 + 0*1/3 = 0: impossible, and the belief is kept.
    with pytest.raises(ZeroEvidenceError, match="only_a"):
        f.update("only_a")
    assert f.belief == r.posterior
    assert len(f.history) == 1


def freespace_models() -> tuple[Categorical, ControlledTransition, LikelihoodTable]:
    """A small BR-style freespace filter, states FS (free space) and OB (obstacle).

    move: the scene ahead changes, P(FS | move, FS) = 3/4, P(FS | move, OB) = 1/4.
    stop: the scene stays, identity.
    Sensor: P(z=fs | FS) = 4/5, P(z=fs | OB) = 1/5.
    """
    states = ("FS", "OB")
    trans = ControlledTransition(
        {"move": [[F(3, 4), F(1, 4)], [F(1, 4), F(3, 4)]], "stop": [[1, 0], [0, 1]]}, states
    )
    sensor = LikelihoodTable({"fs": [F(4, 5), F(1, 5)], "ob": [F(1, 5), F(4, 5)]}, states)
    return Categorical([F(1, 2), F(1, 2)], states), trans, sensor


# Hand-worked posteriors P(FS) of the six steps below.
#  1 stop, fs: pbar = (1/2, 1/2); product = (2/5, 1/10); eta = 1/2;     post = (4/5, 1/5)
#  2 stop, fs: pbar = (4/5, 1/5); product = (16/25, 1/25); eta = 17/25; post = (16/17, 1/17)
#  3 move, ob: pbar = (3/4*16/17 + 1/4*1/17, 1/4*16/17 + 3/4*1/17) = (49/68, 19/68)
#              product = (49/68*1/5, 19/68*4/5) = (49/340, 76/340); eta = 125/340
#              post = (49/125, 76/125)
#  4 move, fs: pbar = ((3*49 + 76)/500, (49 + 3*76)/500) = (223/500, 277/500)
#              product = (892/2500, 277/2500); eta = 1169/2500; post = (892/1169, 277/1169)
#  5 stop, fs: product = (892/1169*4/5, 277/1169*1/5) = (3568/5845, 277/5845); eta = 3845/5845
#              post = (3568/3845, 277/3845)
#  6 stop, fs: product = (14272/19225, 277/19225); eta = 14549/19225; post = (14272/14549, ...)
CONTROLS = ["stop", "stop", "move", "move", "stop", "stop"]
SENSED = ["fs", "fs", "ob", "fs", "fs", "fs"]
P_FS = [F(4, 5), F(16, 17), F(49, 125), F(892, 1169), F(3568, 3845), F(14272, 14549)]
ETA = [F(1, 2), F(17, 25), F(125, 340), F(1169, 2500), F(3845, 5845), F(14549, 19225)]


def test_move_stop_sequence_with_averaged_posterior_decision() -> None:
    f = DiscreteBayesFilter(*freespace_models())
    records = f.run(CONTROLS, SENSED)
    assert [r.posterior["FS"] for r in records] == P_FS
    assert [r.evidence for r in records] == ETA
    assert records[2].predicted.probs.tolist() == [F(49, 68), F(19, 68)]
    assert records[3].predicted.probs.tolist() == [F(223, 500), F(277, 500)]
    # Averaged rule, window 3, threshold 4/5 (exact):
    #  after 3: (4/5 + 16/17 + 49/125)/3 = (1700 + 2000 + 833)/2125/3 = 1511/2125 < 4/5 -> False
    #  after 4: (16/17 + 49/125 + 892/1169)/3 ~ (0.941 + 0.392 + 0.763)/3 = 0.699  -> False
    #  after 5: (49/125 + 892/1169 + 3568/3845)/3 ~ (0.392 + 0.763 + 0.928)/3 = 0.694 -> False
    #  after 6: (892/1169 + 3568/3845 + 14272/14549)/3 ~ (0.763 + 0.928 + 0.981)/3 = 0.891 -> True
    rule = AveragedPosteriorDecision("FS", threshold=F(4, 5), window=3)
    decisions = []
    for i, r in enumerate(records):
        decisions.append(rule.update(r.posterior))
        if i == 2:
            assert rule.mean == F(1511, 2125)
    assert decisions == [None, None, False, False, False, True]
    assert rule.mean == (P_FS[3] + P_FS[4] + P_FS[5]) / 3
    assert averaged_posterior_decision([r.posterior for r in records], "FS", F(4, 5), 3) is True
    assert averaged_posterior_decision([r.posterior for r in records[:5]], "FS", F(4, 5), 3) is False
    # Last-posterior rule: 49/125 < 4/5 at step 3, 14272/14549 >= 4/5 at step 6.
    last = LastPosteriorDecision("FS", F(4, 5))
    assert [last.update(r.posterior) for r in records] == [True, True, False, False, True, True]
    assert last_posterior_decision([r.posterior for r in records[:3]], "FS", F(4, 5)) is False


def test_sprt_on_the_freespace_sequence() -> None:
    # alpha = beta = 0.05: A = log(0.95/0.05) = log 19 ~ 2.944, B = -log 19.
    # One "fs" adds log(P(fs|FS)/P(fs|OB)) = log(4/5 / 1/5) = log 4 ~ 1.386, one "ob" log(1/4).
    # z = fs, ob, fs, fs, fs: Lambda = 1.386, 0, 1.386, 2.773, 4.159 -> H1 first at step 5.
    prior, trans, sensor = freespace_models()
    f = DiscreteBayesFilter(prior, None, sensor)
    test = SPRT(0.05, 0.05, h1="FS")
    assert test.upper == pytest.approx(np.log(19)) and test.lower == pytest.approx(-np.log(19))
    out = [test.update_record(f.step(None, z)) for z in ["fs", "ob", "fs", "fs", "fs"]]
    assert out == [None, None, None, None, True]
    assert test.llr == pytest.approx(3 * np.log(4))
    # From posteriors with the prior log-odds 0 (static state) the test agrees.
    by_post = SPRT(0.05, 0.05, h1="FS")
    assert [by_post.update(r.posterior) for r in f.history] == out
    assert sprt_decision([np.log(4), -np.log(4), np.log(4), np.log(4), np.log(4)]) == (True, 5)
    assert sprt_decision([-np.log(4)] * 3) == (False, 3)  # -4.159 <= -2.944 at step 3


def test_explain_for_a_prediction_only_and_a_likelihood_vector() -> None:
    f = DiscreteBayesFilter(*door_models(exact=True))
    text = f.step("push").explain()
    # push from (1/2, 1/2): (1/2 + 4/5 * 1/2, 1/5 * 1/2) = (9/10, 1/10); nothing to normalise
    assert text.splitlines()[0] == "step: predict u='push'"
    assert text.splitlines()[2].split() == ["open", "1/2", "9/10", "-", "-", "9/10"]
    assert "normaliser" not in text
    f.update([F(1, 9), 1])
    # (1/9 * 9/10, 1 * 1/10) = (1/10, 1/10), eta = 1/5, posterior (1/2, 1/2)
    text = f.history[-1].explain()
    assert text.splitlines()[0] == "step: update with a likelihood vector"
    assert text.splitlines()[2].split() == ["open", "9/10", "9/10", "1/9", "1/10", "1/2"]
    assert "eta = sum(product) = 1/5" in text


def test_sprt_reads_a_log_space_record_whose_likelihoods_underflow() -> None:
    # log L = (-745, -746): each likelihood is below 5e-324 or near it, but the ratio is e^1. By hand,
    # Wald's upper bound for alpha = beta = 0.05 is log(0.95 / 0.05) = 2.944..., so one step (llr 1)
    # and two (llr 2) leave the test undecided and the third (llr 3) accepts h1. Before, the record's
    # exp(log L) was read: ratio inf and h1 accepted after one weak step, or 0/0 an error.
    g = LogDiscreteBayesFilter(Categorical([0.5, 0.5], ("FS", "OB")))
    test = SPRT(0.05, 0.05, h1="FS")
    for k, (a, b) in enumerate([(-745.0, -746.0), (-800.0, -801.0), (-900.0, -901.0)], start=1):
        g.update_log([a, b])
        decision = test.update_record(g.history[-1])
        assert test.llr == pytest.approx(float(k))
        assert decision is (True if k == 3 else None)
    assert np.array_equal(g.history[-1].log_likelihood, [-900.0, -901.0])
    text = g.history[-1].explain()
    assert "log likelihood" in text and "-900" in text and "-901" in text
    # an impossible h0 in log space: llr +inf, accepted
    g2 = LogDiscreteBayesFilter(Categorical([0.5, 0.5], ("FS", "OB")))
    g2.update_log([-1.0, -np.inf])
    assert SPRT(0.05, 0.05, h1="FS").update_record(g2.history[-1]) is True
