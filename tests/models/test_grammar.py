"""Grammar-constrained decoding: type-stack viability, tag budget, <END> only when done."""

from __future__ import annotations

import pytest
import torch

from nsman.models.components.grammar import DecodeConstraint, gold_masks
from nsman.models.components.seq2seq import END, PAD, Seq2Seq, Vocab, program_vocabulary
from nsman.models.components.tags import abstract

TOKENS = program_vocabulary()


def _query(words: str, tags: str):
    return abstract(words.split(), tags.split())


def _allowed(c: DecodeConstraint, b: int = 0) -> set[str]:
    return {t for t, ok in zip(TOKENS, c.allowed(b)) if ok}


def test_prefix_rules_follow_types_and_tags():
    q = _query("what color is the mug ?", "O O O O B-CAT O")
    c = DecodeConstraint(TOKENS, [q])
    first = _allowed(c)
    assert first == {"scene"}  # nothing else has its inputs on an empty stack
    c.advance([TOKENS.index("scene")])
    nxt = _allowed(c)
    assert "filter_category[CAT]" in nxt and "unique" in nxt and "count" in nxt
    assert "filter_color[COL]" not in nxt  # the query has no COL phrase
    assert "query_color" not in nxt  # needs an Obj, the stack holds an ObjSet
    assert "<END>" not in nxt  # the CAT phrase is still unbound
    for t in ("filter_category[CAT]", "unique", "query_color"):
        c.advance([TOKENS.index(t)])
    done = _allowed(c)
    assert "<END>" in done
    assert "filter_category[CAT]" not in done  # its one phrase is used


def test_end_needs_a_single_value_and_depth_is_bounded():
    q = _query("are there more mugs than bowls ?", "O O O B-CAT O B-CAT O")
    c = DecodeConstraint(TOKENS, [q], max_depth=2)
    for t in ("scene", "filter_category[CAT]", "count", "scene", "filter_category[CAT]", "count"):
        assert t in _allowed(c), t
        c.advance([TOKENS.index(t)])
    a = _allowed(c)
    assert "<END>" not in a and "greater" in a
    assert "scene" not in a  # a third value would exceed max_depth=2
    c.advance([TOKENS.index("greater")])
    assert "<END>" in _allowed(c)


def test_gold_masks_allow_gold_and_constrained_greedy_ends_well_typed():
    torch.manual_seed(0)
    vocab = Vocab(TOKENS)
    q = _query("what color is the mug ?", "O O O O B-CAT O")
    gold = ["scene", "filter_category[CAT]", "unique", "query_color"]
    tgt = torch.tensor([vocab.encode(gold) + [END, PAD]])
    m = gold_masks(TOKENS, [q], tgt)
    assert m.shape == (1, 6, len(TOKENS))
    assert all(bool(m[0, t, tgt[0, t]]) for t in range(5))
    assert int(m[0, 0].sum()) == 1  # only scene at step 0
    # an untrained decoder under the constraint still emits a well-typed program using the phrase once
    net = Seq2Seq(10, len(TOKENS), hidden=16, embed=8)
    src = torch.tensor([[4, 5, 6, 7, 8, 9]])
    ids, _ = net.greedy(src, torch.tensor([6]), 30, DecodeConstraint(TOKENS, [q]))
    toks = vocab.decode(ids[0].tolist())
    from nsman.dsl.program import parse_program
    from nsman.dsl.typecheck import check

    if END in ids[0].tolist():
        check(parse_program(" ".join(t.replace("[CAT]", "[mug]") for t in toks)))
        assert sum(t == "filter_category[CAT]" for t in toks) == 1


def test_an_action_is_only_allowed_as_the_last_step():
    q = _query("grasp the mug left of the bowl", "O O B-CAT B-REL I-REL O B-CAT")
    c = DecodeConstraint(TOKENS, [q])
    for t in ("scene", "filter_category[CAT]", "unique"):
        c.advance([TOKENS.index(t)])
    assert "grasp" not in _allowed(c)  # REL and one CAT are still unbound
    for t in ("relate[REL]", "filter_category[CAT]", "unique"):
        c.advance([TOKENS.index(t)])
    assert "grasp" in _allowed(c)


def test_a_dead_end_allows_only_end():
    q = _query("is there a mug ? the bowl", "O O O B-CAT O O B-CAT")
    c = DecodeConstraint(TOKENS, [q], max_depth=1)
    for t in ("scene", "filter_category[CAT]", "exist"):
        c.advance([TOKENS.index(t)])
    assert _allowed(c) == {"<END>"}  # a Bool at the depth limit, a CAT left: nothing viable


def test_beam_search_width_one_is_greedy_and_beams_are_sorted_well_typed_programs():
    torch.manual_seed(0)
    vocab = Vocab(TOKENS)
    qs = [_query("what color is the mug ?", "O O O O B-CAT O"), _query("are there more mugs than red bowls ?",
                                                                       "O O O B-CAT O B-COL B-CAT O")]
    net = Seq2Seq(12, len(TOKENS), hidden=16, embed=8).eval()
    src = torch.tensor([[4, 5, 6, 7, 8, 9, 0, 0], [4, 5, 6, 7, 8, 10, 11, 9]])
    lengths = torch.tensor([6, 8])
    g_ids, g_alpha = net.greedy(src, lengths, 30, DecodeConstraint(TOKENS, qs))
    b_ids, b_scores, b_alpha = net.beam(src, lengths, 1, 30, DecodeConstraint(TOKENS, qs))
    for i in range(2):
        assert vocab.decode(b_ids[i, 0].tolist()) == vocab.decode(g_ids[i].tolist())
    k = 4
    ids, scores, alpha = net.beam(src, lengths, k, 30, DecodeConstraint(TOKENS, [q for q in qs for _ in range(k)]))
    assert ids.shape[:2] == (2, k) and alpha.shape[:3] == (2, k, ids.shape[2]) and alpha.shape[3] == 8
    assert bool((scores[:, :-1] >= scores[:, 1:]).all())  # best first
    from nsman.dsl.program import parse_program
    from nsman.dsl.typecheck import check

    for i, q in enumerate(qs):
        seqs = [tuple(vocab.decode(ids[i, j].tolist())) for j in range(k) if not torch.isinf(scores[i, j])]
        assert len(set(seqs)) == len(seqs) and seqs  # distinct beams
        for toks in seqs:
            if END in ids[i, seqs.index(toks)].tolist():
                check(parse_program(" ".join(t.replace("[CAT]", "[mug]").replace("[COL]", "[red]") for t in toks)))
        # a beam's score is its log-probability under the constrained policy, recomputed by teacher forcing
        row = ids[i, 0].tolist()
        row = row[: row.index(END) + 1]
        tgt_in = torch.tensor([[1] + row[:-1]])
        with torch.no_grad():
            logits, _ = net(src[i:i + 1, : int(lengths[i])], lengths[i:i + 1], tgt_in)
            logits[:, :, PAD] = float("-inf")
            logits[:, :, 1] = float("-inf")
            logits = logits.masked_fill(~gold_masks(TOKENS, [q], torch.tensor([row])), float("-inf"))
            lp = logits.log_softmax(-1)[0, torch.arange(len(row)), torch.tensor(row)].sum()
        assert float(lp) == pytest.approx(float(scores[i, 0]), abs=1e-4)


def test_finished_rows_are_skipped_without_changing_any_decoding(monkeypatch):
    """Greedy and beam decode only the rows still running; the result equals decoding every row each step."""
    torch.manual_seed(1)
    qs = [_query("what color is the mug ?", "O O O O B-CAT O"), _query("how many red bowls are there ?",
                                                                       "O O B-COL B-CAT O O O"),
          _query("are there more mugs than red bowls ?", "O O O B-CAT O B-COL B-CAT O")]
    net = Seq2Seq(12, len(TOKENS), hidden=16, embed=8).eval()
    src = torch.tensor([[4, 5, 6, 7, 8, 9, 0, 0], [4, 5, 10, 7, 8, 9, 0, 0], [4, 5, 6, 7, 8, 10, 11, 9]])
    lengths = torch.tensor([6, 6, 8])
    k = 3

    def run():
        g = net.greedy(src, lengths, 30, DecodeConstraint(TOKENS, qs))
        b = net.beam(src, lengths, k, 30, DecodeConstraint(TOKENS, [q for q in qs for _ in range(k)]))
        return g, b

    calls = []
    step = net._step
    monkeypatch.setattr(net, "_step", lambda enc, *a: calls.append(len(enc)) or step(enc, *a))
    (g_ids, g_alpha), (b_ids, b_scores, b_alpha) = run()
    assert min(calls) < max(calls)  # rows dropped out as they finished

    def every_row(enc, mask, tok, state, live):
        logits, alpha, state = step(enc, mask, tok, state)
        return logits.squeeze(1), alpha, state

    monkeypatch.setattr(net, "_rows_step", every_row)
    (g2, ga2), (b2, bs2, ba2) = run()
    assert torch.equal(g_ids, g2) and torch.equal(b_ids, b2) and torch.equal(b_scores, bs2)
    live = g_ids != PAD  # attention of a finished row is not defined by either; compare where decoding ran
    assert torch.allclose(g_alpha[live], ga2[live])


def _stepwise_sample(net: Seq2Seq, src, lengths, max_len, constraint):
    """The sampler as it was before the teacher-forced log-probs: one graph step per token."""
    enc, state = net.encode(src, lengths)
    mask = src != PAD
    tok = torch.full((src.shape[0], 1), 1, dtype=torch.long)
    ids, logps = [], []
    done = torch.zeros(src.shape[0], dtype=torch.bool)
    for _ in range(max_len):
        logits, _, state = net._step(enc, mask, tok, state)
        logits = logits.clone()
        logits[:, :, PAD] = float("-inf")
        logits[:, :, 1] = float("-inf")
        logits = logits.masked_fill(~constraint.mask().unsqueeze(1), float("-inf"))
        dist = torch.distributions.Categorical(logits=logits.squeeze(1))
        t = dist.sample()
        logps.append(dist.log_prob(t).masked_fill(done, 0.0).unsqueeze(1))
        t = t.masked_fill(done, PAD)
        ids.append(t.unsqueeze(1))
        constraint.advance(t.tolist())
        done = done | (t == END)
        tok = t.unsqueeze(1)
        if bool(done.all()):
            break
    return torch.cat(ids, 1), torch.cat(logps, 1)


def test_sampled_log_probs_by_teacher_forcing_equal_the_stepwise_graph():
    """REINFORCE's sampler draws without a graph and scores the draws in one teacher-forced pass: the same
    tokens (same random stream), log-probs and gradients as scoring each step as it is drawn."""
    qs = [_query("what color is the mug ?", "O O O O B-CAT O"), _query("how many red bowls are there ?",
                                                                       "O O B-COL B-CAT O O O"),
          _query("are there more mugs than red bowls ?", "O O O B-CAT O B-COL B-CAT O")] * 4
    torch.manual_seed(3)
    net = Seq2Seq(12, len(TOKENS), hidden=16, embed=8).eval()
    src = torch.tensor([[4, 5, 6, 7, 8, 9, 0, 0], [4, 5, 10, 7, 8, 9, 0, 0], [4, 5, 6, 7, 8, 10, 11, 9]] * 4)
    lengths = torch.tensor([6, 6, 8] * 4)
    torch.manual_seed(7)
    ids, lp, alpha = net.sample(src, lengths, 30, DecodeConstraint(TOKENS, qs))
    (lp.sum(1) * torch.arange(1.0, 13.0)).sum().backward()
    grads = {n: p.grad.clone() for n, p in net.named_parameters() if p.grad is not None}
    net.zero_grad()
    torch.manual_seed(7)
    ref_ids, ref_lp = _stepwise_sample(net, src, lengths, 30, DecodeConstraint(TOKENS, qs))
    (ref_lp.sum(1) * torch.arange(1.0, 13.0)).sum().backward()
    assert torch.equal(ids, ref_ids) and len({tuple(r) for r in ids.tolist()}) > 3  # several distinct draws
    assert alpha.shape[:2] == ids.shape and not alpha.requires_grad
    assert torch.allclose(lp, ref_lp, atol=1e-5) and bool((lp[ids == PAD] == 0).all())
    for n, p in net.named_parameters():
        if p.grad is not None or n in grads:
            assert torch.allclose(grads[n], p.grad, atol=1e-5), n
    # repeats: each input encoded once for its draws, the same draws as repeating the input rows
    net.zero_grad()
    torch.manual_seed(5)
    r_ids, r_lp, _ = net.sample(src[:3], lengths[:3], 30, DecodeConstraint(TOKENS, [q for q in qs[:3] for _ in range(4)]),
                                repeats=4)
    (r_lp.sum(1) * torch.arange(1.0, 13.0)).sum().backward()
    r_grads = {n: p.grad.clone() for n, p in net.named_parameters() if p.grad is not None}
    net.zero_grad()
    torch.manual_seed(5)
    rows = torch.arange(3).repeat_interleave(4)
    ref_ids, ref_lp = _stepwise_sample(net, src[rows], lengths[rows], 30, DecodeConstraint(TOKENS, [qs[i] for i in rows]))
    (ref_lp.sum(1) * torch.arange(1.0, 13.0)).sum().backward()
    assert torch.equal(r_ids, ref_ids) and torch.allclose(r_lp, ref_lp, atol=1e-5)
    for n, p in net.named_parameters():
        if p.grad is not None or n in r_grads:
            assert torch.allclose(r_grads[n], p.grad, atol=1e-5), n


def test_completable_states_are_those_of_a_search_per_answer_type():
    """One state graph serves every answer-type restriction, of value types or of terminal primitives (the
    fixpoint computed per restriction agrees)."""
    from nsman.dsl.primitives import Type
    from nsman.models.components import grammar as g

    sigs = sorted({(i, o, g._TAG_KIND[t] if t >= 0 else -1) for i, o, t in g._SIGS}, key=str)
    for answers in (None, frozenset({Type.INT}), frozenset({Type.BOOL, Type.OBJ}), frozenset({Type.ACTION}),
                    frozenset({"greater"}), frozenset({"exist", Type.INT}), frozenset({"pick_and_place", "less"})):
        ends = g.ends_of(answers)
        succ: dict = {}
        todo = [((), tuple(m >> i & 1 for i in range(4))) for m in range(16)]
        while todo:
            st = todo.pop()
            if st in succ:
                continue
            nxt = []
            for sig in sigs:
                if ends is not None and sig[1] in g.TERMINAL and sig not in ends.kind_sigs:
                    continue  # the grammar with the restriction built in
                after = g._step(st[0], st[1], sig, 3)
                if after is not None:
                    nxt += [after] + ([(after[0], st[1])] if sig[2] >= 0 and sig[1] not in g.TERMINAL else [])
            succ[st] = nxt
            todo += [n for n in nxt if n not in succ]
        good = {st for st in succ if len(st[0]) == 1 and not any(st[1]) and (ends is None or st[0][0] in ends.types)}
        changed = True
        while changed:
            new = {st for st, nxt in succ.items() if st not in good and any(n in good for n in nxt)}
            good |= new
            changed = bool(new)
        assert g._completable_states(3, ends) == frozenset(good), answers


def test_teacher_forcing_over_rows_of_different_lengths_gives_each_rows_own_decoding():
    """A padded batch's valid positions have the logits, attention and gradients of decoding each row alone,
    unpadded (REINFORCE scores its samples and the supervised term its programs this way)."""
    torch.manual_seed(2)
    net = Seq2Seq(12, len(TOKENS), hidden=16, embed=8).eval()
    src = torch.tensor([[4, 5, 6, 7, 8, 9, 0, 0], [4, 5, 10, 7, 8, 9, 11, 9]])
    lengths = torch.tensor([6, 8])
    tgt_in = torch.tensor([[1, 5, 6, 7, 8, 9, 10], [1, 7, 8, 0, 0, 0, 0]])
    logits, alpha = net(src, lengths, tgt_in)
    (logits[0].sum() + logits[1, :3].sum()).backward()
    grads = {n: p.grad.clone() for n, p in net.named_parameters() if p.grad is not None}
    net.zero_grad()
    one = [net(src[i:i + 1, : int(lengths[i])], lengths[i:i + 1], tgt_in[i:i + 1, :n]) for i, n in ((0, 7), (1, 3))]
    assert torch.allclose(logits[0], one[0][0][0], atol=1e-6) and torch.allclose(logits[1, :3], one[1][0][0], atol=1e-6)
    assert torch.allclose(alpha[1, :3, :8], one[1][1][0], atol=1e-6)
    (one[0][0].sum() + one[1][0].sum()).backward()
    for n, p in net.named_parameters():
        if n in grads:
            assert torch.allclose(grads[n], p.grad, atol=1e-5), n


def test_grammar_states_are_shared_per_vocabulary_and_depth_and_keyed_by_the_answer_classes():
    """The grammar's states and rows are kept once per (output vocabulary, depth) for every constraint: a
    constraint restricted to another answer class, or of another depth, gets its own rows, and each row is
    the one built afresh (no cache at all)."""
    from nsman.dsl.primitives import Type
    from nsman.models.components import grammar as g

    q = _query("are there more mugs than bowls ?", "O O O B-CAT O B-CAT O")
    prefix = ("scene", "filter_category[CAT]", "count", "scene", "filter_category[CAT]", "count")

    def after_prefix(n=6, **kw):
        c = DecodeConstraint(TOKENS, [q], **kw)
        for t in prefix[:n]:
            c.advance([TOKENS.index(t)])
        return c

    greater, less, free = (after_prefix(answers=[a]) for a in (frozenset({"greater"}), frozenset({"less"}), None))
    assert greater._states is less._states is free._states
    assert after_prefix(max_depth=1)._states is not free._states
    assert {"greater"} <= _allowed(greater) and "less" not in _allowed(greater)
    assert {"less"} <= _allowed(less) and "greater" not in _allowed(less)
    assert {"greater", "less"} <= _allowed(free)
    assert "scene" not in _allowed(after_prefix(3, max_depth=1)) and "scene" in _allowed(after_prefix(3))
    assert greater.stacks == [(Type.INT, Type.INT)] and greater.left == [(0,) * 6]
    cached = [c.mask() for c in (greater, less, free)]
    assert all(torch.equal(c.forbidden(), ~m) for c, m in zip((greater, less, free), cached))
    g._states.cache_clear()  # a fresh table: the same rows
    fresh = [after_prefix(answers=[a]).mask() for a in (frozenset({"greater"}), frozenset({"less"}), None)]
    assert all(torch.equal(a, b) for a, b in zip(cached, fresh))
    # finished rows allow everything (forbid nothing); reorder moves states and ends together
    c = DecodeConstraint(TOKENS, [q, q])
    c.advance([TOKENS.index("scene"), TOKENS.index("<END>")])
    assert c.done == [False, True] and bool(c.mask()[1].all()) and not bool(c.forbidden()[1].any())
    c.reorder([1, 0])
    assert c.done == [True, False] and c.stacks[1] == (Type.OBJSET,)


def test_an_allowed_row_depends_on_unbound_counts_up_to_two_only():
    """States that differ only in unbound counts above 2 share their row (grammar.row_key): the rows built
    for the exact counts and for the capped ones agree."""
    import random

    from nsman.dsl.primitives import Type
    from nsman.models.components import grammar as g

    c = DecodeConstraint(TOKENS, [_query("what color is the mug ?", "O O O O B-CAT O")])
    stacks = sorted({st[0] for st in g._state_graph(4)[0]}, key=str)
    ends = [None] + [g.ends_of(frozenset(a)) for a in ({Type.BOOL}, {Type.INT}, {"greater"}, {"grasp"}, {Type.COLOR, Type.OBJ})]
    rnd = random.Random(0)
    for _ in range(1500):
        key = (rnd.choice(stacks), tuple(rnd.choice((0, 0, 1, 2, 3, 5)) for _ in range(6)), rnd.choice(ends))
        assert torch.equal(c._compute_row(*key), c._compute_row(*g.row_key(key))), key


def _reference_beam(net: Seq2Seq, src, lengths, k, max_len, constraint=None):
    """Beam search as it was written first: every step's token ids and attention concatenated onto the kept
    beams' (reindexed by parent), finished beams as a tensor mask."""
    enc, state = net.encode(src, lengths)
    b, s = src.shape
    enc, mask, state = enc.repeat_interleave(k, 0), (src != PAD).repeat_interleave(k, 0), state.repeat_interleave(k, 1)
    scores = torch.full((b, k), float("-inf"))
    scores[:, 0] = 0.0
    tok = torch.full((b * k, 1), 1, dtype=torch.long)
    done = torch.zeros(b * k, dtype=torch.bool)
    ids, alphas = torch.zeros((b * k, 0), dtype=torch.long), torch.zeros((b * k, 0, s))
    for _ in range(max_len):
        live = (~done).nonzero().squeeze(1)
        logits, alpha, state = net._rows_step(enc, mask, tok, state, None if len(live) == len(done) else live)
        logits[:, PAD] = float("-inf")
        logits[:, 1] = float("-inf")
        if constraint is not None:
            logits = logits.masked_fill(~constraint.mask(), float("-inf"))
        logp = logits.log_softmax(-1)
        logp[done] = float("-inf")
        logp[done, PAD] = 0.0
        v = logp.shape[-1]
        scores, flat = (scores.reshape(b * k, 1) + logp).reshape(b, k * v).topk(k, dim=-1)
        parent = (flat // v + torch.arange(b)[:, None] * k).reshape(-1)
        dead = torch.isinf(scores).reshape(-1)
        t = (flat % v).reshape(-1).masked_fill(dead, PAD)
        state = state[:, parent]
        ids = torch.cat([ids[parent], t[:, None]], 1)
        alphas = torch.cat([alphas[parent], alpha[parent]], 1)
        done = done[parent]
        if constraint is not None:
            constraint.reorder(parent.tolist())
            constraint.advance(t.tolist())
        done = done | (t == END) | (t == PAD) | dead
        tok = t[:, None]
        if bool(done.all()):
            break
    return ids.reshape(b, k, -1), scores, alphas.reshape(b, k, ids.shape[1], s)


def test_beam_bookkeeping_gives_the_step_by_step_concatenation_bit_for_bit():
    """The beam keeps parents and tokens in lists and gathers ids and attention once at the end: the same ids,
    scores and attention, bit for bit, as concatenating them onto the kept beams at every step (beams that
    finish early, inputs with fewer than k programs, with and without the grammar)."""
    qs = [_query("what color is the mug ?", "O O O O B-CAT O"), _query("how many red bowls are there ?",
                                                                       "O O B-COL B-CAT O O O"),
          _query("are there more mugs than red bowls ?", "O O O B-CAT O B-COL B-CAT O")]
    src = torch.tensor([[4, 5, 6, 7, 8, 9, 0, 0], [4, 5, 10, 7, 8, 9, 0, 0], [4, 5, 6, 7, 8, 10, 11, 9]])
    lengths = torch.tensor([6, 6, 8])
    for seed in range(3):
        torch.manual_seed(seed)
        net = Seq2Seq(12, len(TOKENS), hidden=16, embed=8).eval()
        for k, max_len, grammar in ((1, 30, True), (3, 30, True), (5, 30, True), (3, 4, True), (3, 30, False)):
            got, want = (f(net, src, lengths, k, max_len, DecodeConstraint(TOKENS, [q for q in qs for _ in range(k)])
                           if grammar else None) for f in (Seq2Seq.beam, _reference_beam))
            for a, b in zip(got, want):
                assert a.dtype == b.dtype and a.shape == b.shape and a.is_contiguous() and torch.equal(a, b), (seed, k)
