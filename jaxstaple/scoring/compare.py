"""Paired comparison of two trackers over the same sequences, with a bootstrap interval.

Per-sequence outcomes are bimodal (a sequence is kept or lost), so a difference of means over a few
dozen clips is noisy: two clips that flip move it by 0.05. The honest summary of "A against B" is the
paired difference d_i = score_A(i) - score_B(i) over sequences i, its mean, a bootstrap 95% interval
of that mean (sequences resampled with replacement, a fixed seed so the interval is reproducible),
the counts of sequences won, lost and tied, and the names of the sequences that changed the most.

NumPy only (no jax), so reports and experiments use it without a device.
"""
from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["MetricComparison", "Comparison", "BootstrapSettings", "paired_bootstrap", "compare_scores",
           "bootstrap_settings", "format_comparison", "parse_compare_pairs"]

# |d| below this counts as a tie: one frame in a 100-frame clip moves precision by 0.01.
TIE_TOLERANCE = 0.01
# A sequence "flipped" when its precision changes by at least this much: that is a track kept by one
# tracker and lost by the other, not a few frames of drift (the outcome is bimodal, docs/results.md).
FLIP_THRESHOLD = 0.3


@dataclasses.dataclass(frozen=True)
class MetricComparison:
    """Paired statistics of one metric (precision or AUC) of A minus B."""

    metric: str
    mean_a: float
    mean_b: float
    mean_diff: float
    ci_low: float
    ci_high: float
    wins: int          # sequences where A > B + TIE_TOLERANCE
    losses: int        # sequences where A < B - TIE_TOLERANCE
    ties: int

    def as_dict(self) -> dict:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in dataclasses.asdict(self).items()}


@dataclasses.dataclass(frozen=True)
class Comparison:
    """A against B on the sequences both have."""

    a: str
    b: str
    sequences: tuple[str, ...]
    precision: MetricComparison
    auc: MetricComparison
    gained: tuple[tuple[str, float], ...]   # (sequence, precision difference >= FLIP_THRESHOLD), largest first
    lost: tuple[tuple[str, float], ...]     # (sequence, difference <= -FLIP_THRESHOLD), worst first

    def as_dict(self) -> dict:
        return {"a": self.a, "b": self.b, "num_sequences": len(self.sequences),
                "precision": self.precision.as_dict(), "auc": self.auc.as_dict(),
                "gained": [[s, round(d, 4)] for s, d in self.gained],
                "lost": [[s, round(d, 4)] for s, d in self.lost]}


def paired_bootstrap(diffs: ArrayLike, *, num_resamples: int = 10000, seed: int = 0,
                     level: float = 0.95) -> tuple[float, float, float]:
    """Percentile bootstrap interval of mean(diffs). diffs: float[n]. Returns (mean, low, high);
    n = 1 gives a zero-width interval, n = 0 NaNs."""
    d = np.asarray(diffs, np.float64)
    if d.size == 0:
        return float("nan"), float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, d.size, size=(num_resamples, d.size))
    means = d[idx].mean(axis=1)
    alpha = (1.0 - level) / 2
    return float(d.mean()), float(np.quantile(means, alpha)), float(np.quantile(means, 1 - alpha))


def _metric(name: str, a: np.ndarray, b: np.ndarray, seed: int) -> MetricComparison:
    d = a - b
    mean, lo, hi = paired_bootstrap(d, seed=seed)
    return MetricComparison(name, float(a.mean()), float(b.mean()), mean, lo, hi,
                            int(np.sum(d > TIE_TOLERANCE)), int(np.sum(d < -TIE_TOLERANCE)),
                            int(np.sum(np.abs(d) <= TIE_TOLERANCE)))


def compare_scores(a_name: str, a: Mapping[str, tuple[float, float]], b_name: str,
                   b: Mapping[str, tuple[float, float]], *, seed: int = 0) -> Comparison:
    """Compare per-sequence (precision, auc) maps of A and B over their common sequences.

    Raises ValueError when they share no sequence (a comparison of nothing is a user error)."""
    common = tuple(sorted(set(a) & set(b)))
    if not common:
        raise ValueError(f"{a_name} and {b_name} have no sequence in common")
    pa, pb = np.array([a[s][0] for s in common]), np.array([b[s][0] for s in common])
    aa, ab = np.array([a[s][1] for s in common]), np.array([b[s][1] for s in common])
    d = pa - pb
    order = np.argsort(-d)
    gained = tuple((common[i], float(d[i])) for i in order if d[i] >= FLIP_THRESHOLD)
    lost = tuple((common[i], float(d[i])) for i in order[::-1] if d[i] <= -FLIP_THRESHOLD)
    return Comparison(a_name, b_name, common, _metric("precision", pa, pb, seed), _metric("auc", aa, ab, seed),
                      gained, lost)


@dataclasses.dataclass(frozen=True)
class BootstrapSettings:
    """The resampling behind every interval `compare_scores` gives."""

    num_resamples: int
    level: float
    seed: int


def bootstrap_settings() -> BootstrapSettings:
    """The resampling `compare_scores` uses: paired_bootstrap's defaults and compare_scores' own seed
    (read from their signatures, so a report says what was run)."""
    boot = inspect.signature(paired_bootstrap).parameters
    return BootstrapSettings(num_resamples=boot["num_resamples"].default, level=boot["level"].default,
                             seed=inspect.signature(compare_scores).parameters["seed"].default)


def parse_compare_pairs(values: str | Iterable[str | Sequence[str]] | None) -> list[tuple[str, str]]:
    """`--compare` values -> [(A, B), ...]. Each value is one pair 'A,B' or several 'A,B;C,D'; a list
    of values (the flag repeated) is concatenated. Raises ValueError (one line) on a malformed pair."""
    if values is None:
        return []
    if isinstance(values, str):
        values = [values]
    pairs = []
    for value in values:
        if not isinstance(value, str):          # already a pair
            a, b = value
            pairs.append((str(a), str(b)))
            continue
        for item in value.split(";"):
            if not item.strip():
                continue
            names = [n.strip() for n in item.split(",")]
            if len(names) != 2 or not all(names):
                raise ValueError(f"--compare takes A,B (two tracker names), got {item.strip()!r}")
            pairs.append((names[0], names[1]))
    return pairs


def format_comparison(c: Comparison) -> str:
    """Markdown lines for one comparison (names escaped: a '|' in one would add a column)."""
    from .markdown import md_escape
    a, b = md_escape(c.a), md_escape(c.b)
    lines = [f"**{a} vs {b}** ({len(c.sequences)} sequences; paired difference, bootstrap 95% interval)", "",
             "| metric | " + a + " | " + b + " | difference | 95% interval | won / lost / tied |",
             "|---|---:|---:|---:|---|---|"]
    for m in (c.precision, c.auc):
        lines.append(f"| {m.metric} | {m.mean_a:.3f} | {m.mean_b:.3f} | {m.mean_diff:+.3f} | "
                     f"[{m.ci_low:+.3f}, {m.ci_high:+.3f}] | {m.wins} / {m.losses} / {m.ties} |")
    fmt = lambda items: ", ".join(f"{md_escape(s)} ({d:+.2f})" for s, d in items) or "none"
    lines += ["", f"Precision changed by {FLIP_THRESHOLD} or more: gained {fmt(c.gained)}; lost {fmt(c.lost)}."]
    return "\n".join(lines)
