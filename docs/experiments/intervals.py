"""The paired interval of `packline eval` (src/eval/paired.rs), in the standard library.

A t interval over blocks of windows: the gain is a ratio of sums, its variance the linearised
one from each block's d_b = M_b - (1 + gain) R_b, with the adjacent blocks' covariance counted
(blocks of at least a window's length are 1-dependent), scaled by k / (k - 3), floored at half
the independent-block value, on (k - 1) / 2.5 degrees of freedom. `bootstrap` is the interval it
replaced (2,000 resamples of whole blocks), kept to measure both ways (coverage.py).
"""
import math

MIN_BLOCKS = 4


def _betacf(a, b, x):
    """Continued fraction of the regularised incomplete beta (modified Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 300):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        de = d * c
        h *= de
        if abs(de - 1.0) < 1e-14:
            break
    return h


def _ibeta(a, b, x):
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log(1 - x)
    if x < (a + 1) / (a + b + 2):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1 - x) / b


def t_cdf(t, df):
    tail = 0.5 * _ibeta(df / 2.0, 0.5, df / (df + t * t))
    return 1.0 - tail if t >= 0 else tail


def t_quantile(p, df):
    lo, hi = -1e3, 1e3
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def block_sums(m, r, blocks):
    sums = []
    for i in range(len(m)):
        if i == 0 or blocks[i] != blocks[i - 1]:
            sums.append([0.0, 0.0])
        sums[-1][0] += m[i]
        sums[-1][1] += r[i]
    return sums


_Q = {}


def t_interval(m, r, blocks):
    """(gain, low, high, blocks) as eval gives them; None with no windows or nothing packed."""
    sm, sr = sum(m), sum(r)
    if not m or sr <= 0:
        return None
    rel = sm / sr - 1
    sums = block_sums(m, r, blocks)
    k = len(sums)
    if k < MIN_BLOCKS:
        return rel, -1.0, 1.0, k
    d = [a - (1 + rel) * b for a, b in sums]
    v0 = sum(x * x for x in d)
    lag = sum(d[i] * d[i + 1] for i in range(k - 1))
    v = max(v0 + 2 * lag, 0.5 * v0) * k / (k - 3)
    df = (k - 1) / 2.5
    if df not in _Q:
        _Q[df] = t_quantile(0.975, df)
    half = _Q[df] * math.sqrt(v) / sr
    return rel, rel - half, rel + half, k


def bootstrap(m, r, blocks, rng, resamples=2000):
    """The interval eval gave before: percentiles over resamples of whole blocks."""
    sm, sr = sum(m), sum(r)
    if not m or sr <= 0:
        return None
    sums = block_sums(m, r, blocks)
    k = len(sums)
    samples = []
    for _ in range(resamples):
        idx = [rng.randrange(k) for _ in range(k)]
        s = sum(sums[i][1] for i in idx)
        samples.append(sum(sums[i][0] for i in idx) / s - 1 if s > 0 else 0.0)
    samples.sort()
    return sm / sr - 1, samples[int(0.025 * resamples)], samples[int(0.975 * resamples)], k
