"""The Exact vs variational page's sentences, built from its numbers: each policy's promise
(V(start)) beside what it delivers, and the caption that says which method is optimistic."""

from __future__ import annotations

import math

from rlinf.core.numbers import fmt
from rlinf.study.inference import MethodResult, promise_gap, promise_kept


def achieved(r: MethodResult) -> float:
    """Expected return, a policy that never ends counting as −inf."""
    ret = r.evaluation.expected_return
    return -math.inf if ret is None else ret


def kept(name: str, r: MethodResult) -> str:
    """Whether ``name``'s policy achieves the soft value its V(start) promised, as a whole clause."""
    promised = f"{name} promised {fmt(r.v_start_reward, '.2f')}".strip()
    if promise_kept(r):
        return f"{promised} and delivers it"
    return f"{promised} and falls {fmt(promise_gap(r), '.2f')} short"


def method_numbers(r: MethodResult) -> str:
    """The promise (V(start)) and the outcome (exact expectation, sampled rollouts) of one policy."""
    ev, ro = r.evaluation, r.rollouts
    return (
        f"V(start) {fmt(r.v_start_reward, '.2f')} · soft value its policy achieves "
        f"{fmt(r.policy_soft_value_reward)} · expected return {fmt(ev.expected_return)} in "
        f"{fmt(ev.expected_length)} steps\n{ro.n} rollouts: {ro.success_rate:.0%} reach the goal within "
        f"{ro.max_steps:,} steps, mean return {fmt(ro.mean_return)} in {fmt(ro.mean_length)} steps"
    )


def headline(plain: list[MethodResult], slippery: list[MethodResult], beta: float) -> str:
    """The page's answer in one sentence: on the slippery cliff, does exact inference promise more
    than its policy delivers, and does the variational (soft) policy keep its promise?"""
    by = {r.method: r for r in slippery}
    soft, post = by["soft"], by["posterior"]
    optimistic = post.v_start_reward > soft.v_start_reward and not promise_kept(post)
    opening = (
        "On the slippery cliff exact inference is optimistic"
        if optimistic
        else "On the slippery cliff exact inference is not optimistic here"
    )
    return (
        f"{opening} (β = {beta:g}): the posterior promises V(start) = {fmt(post.v_start_reward, '.2f')} and its "
        f"policy achieves {fmt(post.policy_soft_value_reward)}; the variational (soft) policy "
        f"{kept('', soft).strip()}."
    )


def optimism_caption(plain: list[MethodResult], slippery: list[MethodResult], beta: float, gamma: float) -> list[str]:
    """The posterior's promise against what its policy delivers, in the numbers measured: three
    short paragraphs (promise, soft value achieved, return and rollouts)."""
    by = {r.method: r for r in slippery}
    soft, post, hard = by["soft"], by["posterior"], by["hard"]
    plain_by = {r.method: r for r in plain}
    same = abs(plain_by["soft"].v_start_reward - plain_by["posterior"].v_start_reward)
    higher = post.v_start_reward > soft.v_start_reward
    delivers = "worse" if achieved(post) < achieved(soft) else "not worse"
    promise = (
        f"At β = {beta:g}, γ = {gamma:g}. On the deterministic cliff soft and posterior coincide "
        f"(|ΔV(start)| = {same:.2g}). On the slippery cliff the posterior promises V(start) = "
        f"{fmt(post.v_start_reward, '.2f')}, {'higher' if higher else 'not higher'} than soft's "
        f"{fmt(soft.v_start_reward, '.2f')} (V is in reward units: discounted, entropy bonus included; the "
        f"deterministic cliff's posterior value is {fmt(plain_by['posterior'].v_start_reward, '.2f')})"
        + (" — it plans as if it could choose where the ice sends it." if higher else ".")
    )
    value = (
        "Evaluated under the real dynamics with the same β, γ and units, its policy achieves a soft "
        f"value of {fmt(post.policy_soft_value_reward)}, against soft's {fmt(soft.policy_soft_value_reward)}: "
        f"{kept('soft', soft)}; the posterior {kept('', post).strip()}."
    )
    outcome = (
        f"Its policy's undiscounted expected return is {fmt(post.evaluation.expected_return)} "
        f"in {fmt(post.evaluation.expected_length)} steps, {delivers} than soft's "
        f"{fmt(soft.evaluation.expected_return)} in {fmt(soft.evaluation.expected_length)} steps (hard: "
        f"{fmt(hard.evaluation.expected_return)}). Sampled: {post.rollouts.success_rate:.0%} of the posterior's "
        f"{post.rollouts.n} rollouts reach the goal within {post.rollouts.max_steps:,} steps, against "
        f"{soft.rollouts.success_rate:.0%} of soft's and {hard.rollouts.success_rate:.0%} of hard's."
    )
    return [promise, value, outcome]
