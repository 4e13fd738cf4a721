"""The C reference of ``python -m bench``: Q-learning and soft Q-learning written as a plain C loop
(the same rules, RNG and per-episode outputs as the compiled kernel in rlinf/core/algorithms.py),
built with the machine's C compiler at ``-O2`` and called through ctypes on the same model and
seeds. Its steps/s is the ceiling the kernel's figure is read against; its episodes equal the
kernel's, which ``python -m bench`` checks so that both are known to do the same work.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
import time

import numpy as np

from rlinf.core.algorithms import AgentState, Hyper
from rlinf.core.mdp import TabularMDP

SOURCE = r"""
#include <math.h>
#include <stdint.h>

static inline double uniform(uint64_t *s) {
    uint64_t result = s[0] + s[3], t = s[1] << 17;
    s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t;
    s[3] = (s[3] << 45) | (s[3] >> 19);
    return (double)(result >> 11) * (1.0 / 9007199254740992.0);
}

/* One seed, len(epsilon) episodes: soft != 0 is soft Q-learning at beta, else Q-learning
   (inlined into one function per algorithm, so each loop tests no algorithm flag). */
static inline void train(int soft, int n_s, int n_a, int n_k, const double *cum, const int64_t *next,
                const double *reward, const uint8_t *term, const double *start_cum,
                double *q, uint64_t *rng, int64_t *visits, const double *epsilon, int n_ep,
                double alpha, double gamma, double beta, int64_t max_steps,
                double *out_return, int64_t *out_length, uint8_t *out_trunc, double *out_entropy) {
    double scale = soft ? beta : 1.0;
    for (int e = 0; e < n_ep; e++) {
        double eps = epsilon[e], total = 0.0, ent_sum = 0.0;
        int s = 0;
        if (start_cum[0] < 1.0) { double u = uniform(rng); while (u >= start_cum[s]) s++; }
        int64_t t = 0;
        for (;;) {
            const double *qs = q + (int64_t)s * n_a;
            int explore = uniform(rng) < eps, a = 0;
            double top = qs[0], ent;
            for (int b = 1; b < n_a; b++) top = qs[b] > top ? qs[b] : top;
            if (soft) {
                double weight = 0.0, weighted = 0.0;
                for (int b = 0; b < n_a; b++) {
                    double w = exp(qs[b] - top);
                    weight += w; weighted += w * (qs[b] - top);
                }
                ent = log(weight) - weighted / weight;
                if (!explore) {
                    double u = uniform(rng) * weight, acc = 0.0;
                    a = n_a - 1;
                    for (int b = 0; b < n_a - 1; b++) { acc += exp(qs[b] - top); if (u < acc) { a = b; break; } }
                }
            } else {
                int ties = 0;
                for (int b = 0; b < n_a; b++) ties += qs[b] == top;
                ent = log((double)ties);
                if (!explore) {
                    int pick = ties > 1 ? (int)(uniform(rng) * ties) : 0;
                    for (int b = 0; b < n_a; b++) if (qs[b] == top) { if (pick == 0) { a = b; break; } pick--; }
                }
            }
            if (explore) { a = (int)(uniform(rng) * n_a); if (a > n_a - 1) a = n_a - 1; }
            visits[s]++;
            ent_sum += ent;
            int64_t sa = ((int64_t)s * n_a + a) * n_k;
            int k = 0;
            if (cum[sa] < 1.0) { double u = uniform(rng); while (u >= cum[sa + k]) k++; }
            int s2 = (int)next[sa + k];
            double r = reward[sa + k];
            int done = term[sa + k];
            total += r;
            t++;
            double target = scale * r;
            if (!done) {
                const double *q2 = q + (int64_t)s2 * n_a;
                double best = q2[0];
                for (int b = 1; b < n_a; b++) best = q2[b] > best ? q2[b] : best;
                if (soft) {
                    double weight = 0.0;
                    for (int b = 0; b < n_a; b++) weight += exp(q2[b] - best);
                    target += gamma * (best + log(weight));
                } else {
                    target += gamma * best;
                }
            }
            q[(int64_t)s * n_a + a] += alpha * (target - q[(int64_t)s * n_a + a]);
            if (done || t >= max_steps) { out_trunc[e] = !done; break; }
            s = s2;
        }
        out_return[e] = total;
        out_length[e] = t;
        out_entropy[e] = ent_sum / t;
    }
}

#define ARGS int n_s, int n_a, int n_k, const double *cum, const int64_t *next, const double *reward, \
    const uint8_t *term, const double *start_cum, double *q, uint64_t *rng, int64_t *visits, \
    const double *epsilon, int n_ep, double alpha, double gamma, double beta, int64_t max_steps, \
    double *out_return, int64_t *out_length, uint8_t *out_trunc, double *out_entropy
#define PASS n_s, n_a, n_k, cum, next, reward, term, start_cum, q, rng, visits, epsilon, n_ep, alpha, \
    gamma, beta, max_steps, out_return, out_length, out_trunc, out_entropy
void train_q(ARGS) { train(0, PASS); }
void train_soft(ARGS) { train(1, PASS); }
"""

_FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off")
"""Plain optimisation; no fused multiply-adds, so the C loop rounds as the kernel does."""
_LIBRARY: ctypes.CDLL | None = None


def compiler() -> str | None:
    """The C compiler ``python -m bench`` builds the reference with ($CC, else cc), or None."""
    return shutil.which(os.environ.get("CC", "cc"))


def _library() -> ctypes.CDLL:
    """The reference, compiled once per process into a temporary directory."""
    global _LIBRARY
    if _LIBRARY is None:
        cc = compiler()
        if cc is None:
            raise RuntimeError("no C compiler (set CC or install cc)")
        workdir = tempfile.mkdtemp(prefix="rlinf-c-")
        src, lib = os.path.join(workdir, "ref.c"), os.path.join(workdir, "ref.so")
        with open(src, "w") as f:
            f.write(SOURCE)
        subprocess.run([cc, *_FLAGS, src, "-o", lib, "-lm"], check=True, capture_output=True, timeout=60)
        _LIBRARY = ctypes.CDLL(lib)
        _LIBRARY.train_q.restype = _LIBRARY.train_soft.restype = None
    return _LIBRARY


def _ptr(a: np.ndarray) -> ctypes.c_void_p:
    assert a.flags.c_contiguous
    return ctypes.c_void_p(a.ctypes.data)


def train_c(mdp: TabularMDP, state: AgentState, hyper: Hyper, n_episodes: int) -> dict[str, np.ndarray]:
    """Train every seed of ``state`` (in place) for ``n_episodes`` episodes with the C loop, one
    seed after another on this thread; the per-episode outcomes, as the kernel returns them."""
    if hyper.algo not in ("q", "soft") or hyper.as_printed:
        raise ValueError("the C reference is Q-learning and soft Q-learning, corrected semantics")
    lib = _library()
    cum = np.ascontiguousarray(mdp.prob_cumulative, dtype=np.float64)
    nxt = np.ascontiguousarray(mdp.next_state, dtype=np.int64)
    rew = np.ascontiguousarray(mdp.reward, dtype=np.float64)
    term = np.ascontiguousarray(mdp.terminated, dtype=np.uint8)
    start = np.ascontiguousarray(mdp.start_cumulative, dtype=np.float64)
    eps = np.array([hyper.epsilon(state.episode + i) for i in range(n_episodes)])  # as the kernel schedules ε
    n_seeds, n_s, n_a = state.q.shape
    out = {
        "returns": np.zeros((n_seeds, n_episodes)),
        "lengths": np.zeros((n_seeds, n_episodes), dtype=np.int64),
        "truncated": np.zeros((n_seeds, n_episodes), dtype=np.uint8),
        "entropy": np.zeros((n_seeds, n_episodes)),
    }
    for i in range(n_seeds):
        q, rng, visits = state.q[i].copy(), state.rng[i].copy(), state.visits[i].copy()
        (lib.train_soft if hyper.algo == "soft" else lib.train_q)(
            ctypes.c_int(n_s),
            ctypes.c_int(n_a),
            ctypes.c_int(cum.shape[2]),
            _ptr(cum),
            _ptr(nxt),
            _ptr(rew),
            _ptr(term),
            _ptr(start),
            _ptr(q),
            _ptr(rng),
            _ptr(visits),
            _ptr(eps),
            ctypes.c_int(n_episodes),
            ctypes.c_double(hyper.alpha),
            ctypes.c_double(hyper.gamma),
            ctypes.c_double(hyper.beta),
            ctypes.c_int64(hyper.max_steps),
            *(_ptr(out[k][i]) for k in ("returns", "lengths", "truncated", "entropy")),
        )
        state.q[i], state.rng[i], state.visits[i] = q, rng, visits
    state.episode += n_episodes
    return out


def c_rate(mdp: TabularMDP, hyper: Hyper, seeds: list[int], n_episodes: int) -> tuple[float, dict[str, np.ndarray]]:
    """Steps/s of the C loop on one core over ``seeds`` x ``n_episodes``, and its outcomes."""
    state = AgentState.fresh(mdp, seeds)
    t0 = time.perf_counter()
    out = train_c(mdp, state, hyper, n_episodes)
    return out["lengths"].sum() / (time.perf_counter() - t0), out
