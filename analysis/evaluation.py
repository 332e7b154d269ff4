"""The near-flutter evaluation set: seeded records of the issue's categories, their bounds, a score.

Each case is drawn from a seed (:func:`make_case`): a linear pylon with a backward and a forward
whirl mode in the rig's range (backward 1.6-2.6 Hz at -1 to +1.5 % damping, forward 3.2-4.6 Hz at
1.5-6 %; the thesis's demonstrator has 1.7-2.2 and 3.5-3.9 Hz), an excitation (a free decay, an
ambient record or a tap on the ambient response) and what the category stresses:

=====================  ===========================================================================
category               what the record has
=====================  ===========================================================================
non_circular           anisotropic pylon (stiffness +-10-35 %): elliptical whirl, R 0.3-0.7
close_modes            a planar mode 3-8 % from the backward mode, or whirl modes 15-30 % apart
low_negative_damping   backward damping -1 % to +0.5 % (taps and ambient; growing ambient records)
record_length          30-600 s
coloured_forcing       low-pass turbulence (corner 0.8-4 Hz) or a broad bump (8-20 % damped)
rotor_lines_drift      rotor orders of a drifting rpm (some in band), narrow lines in 1-6 Hz,
                       sensor drift
tap_on_ambient         a tap 5-20x the ambient level anywhere (also in the first 0.5 s)
sample_rate            200 Hz to 2 kHz
acceleration           acceleration channels with the accelerometer's feed-through
combined               (not in the nine) 2-4 of the stresses above at once, e.g. accelerations with
                       rotor lines and a tap; a growing mode is never tapped on, and accelerations are
                       never bump-forced (no bound: see ``_forcing``)
=====================  ===========================================================================

Bounds: :func:`whirlrig.analysis.simulate.record_bounds` (exact Cramer-Rao bound of the damped
exponentials on a free decay; the Whittle Fisher information of the stationary and tap parts on
ambient and tap-on-ambient records). Targets (:func:`score`, the issue's): every true mode found
that the record determines (its damping bound below a quarter of ``max(|zeta|, 0.5 %)``; a mode
buried under a growing one is not, and is then scored only if reported) within 2 % or 5 bounds
in frequency; damping error within ``max(3 b, 5 % |zeta|, 2e-4)`` on free
decays and ``max(4 b, 2e-4)`` on ambient and tap-on-ambient records; the damping sign right where
the truth is more than 3 bounds (and 2e-4) from zero (nearer, no record can tell the sign and the
error target is what applies); the whirl tag right; no identified mode in 1-6 Hz that is not a
true mode.

Development and evaluation use different seeds: :data:`DEV_SEEDS`, :data:`DEV2_SEEDS` and
:data:`DEV3_SEEDS` for tuning; :data:`EVAL_SEEDS` (the tests) were kept apart for the first round
and have since been looked at; :data:`CONFIRM_SEEDS` were used by no one before the second round
was done (looked at since); :data:`CONFIRM3_SEEDS` by no one before the third round was done (looked
at since); :data:`DEV4_SEEDS` is the fourth round's development batch and :data:`CONFIRM4_SEEDS` its
confirmation set (used by no one before that round was done, seen since); :data:`DEV5_SEEDS` and
:data:`CONFIRM5_SEEDS` are the fifth round's (the latter used by no one before that round was done, seen
since); :data:`DEV6_SEEDS` and :data:`CONFIRM6_SEEDS` are the sixth round's, the latter used by no one before
that round was done (seen since); :data:`CONFIRM7_SEEDS` were used once, at the end of the sixth round,
for the one change made after CONFIRM6 had been looked at (seen since); :data:`DEV7_SEEDS` and
:data:`CONFIRM8_SEEDS` are the seventh round's (the latter used once before and once after that round,
seen since); :data:`DEV8_SEEDS` and :data:`CONFIRM9_SEEDS` are the eighth round's, the latter used once on the
code before and once after that round (seen since); :data:`DEV9_SEEDS` and :data:`CONFIRM10_SEEDS` are the
ninth round's, the latter used once on the code before and once after that round (seen since);
:data:`DEV10_SEEDS` and :data:`CONFIRM11_SEEDS` are the tenth round's, the latter used once on the code
before and once after that round (seen since); :data:`DEV11_SEEDS` and :data:`CONFIRM12_SEEDS` are the
eleventh round's, the latter used once on the code before and once after that round (seen since);
:data:`DEV12_SEEDS` and :data:`CONFIRM13_SEEDS` are the twelfth round's, the latter used once on the code
before and once after that round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .simulate import CHANNEL_UNITS, Forcing, LinearPylon, Lines, SimRecord, Tap, record_bounds, simulate

__all__ = ["CATEGORIES", "EXTRA_CATEGORIES", "COMBINED_STREAM", "DEV_SEEDS", "DEV2_SEEDS", "DEV3_SEEDS", "EVAL_SEEDS", "CONFIRM_SEEDS", "CONFIRM3_SEEDS", "DEV4_SEEDS", "CONFIRM4_SEEDS",
           "DEV5_SEEDS", "CONFIRM5_SEEDS", "DEV6_SEEDS", "CONFIRM6_SEEDS", "CONFIRM7_SEEDS", "DEV7_SEEDS", "CONFIRM8_SEEDS",
           "DEV8_SEEDS", "CONFIRM9_SEEDS", "DEV9_SEEDS", "CONFIRM10_SEEDS", "DEV10_SEEDS", "CONFIRM11_SEEDS",
           "DEV11_SEEDS", "CONFIRM12_SEEDS", "DEV12_SEEDS", "CONFIRM13_SEEDS",
           "SEED_SETS", "Case", "ModeScore", "CaseScore", "CategorySummary", "make_case", "std_calibration",
           "score", "summarise", "evaluate"]

CATEGORIES = ("non_circular", "close_modes", "low_negative_damping", "record_length", "coloured_forcing",
              "rotor_lines_drift", "tap_on_ambient", "sample_rate", "acceleration")
#: categories outside the nine (not in the default set, so its figures stay comparable across rounds):
#: ``combined`` draws 2-4 of the nine's stresses at once (e.g. accelerations with rotor lines and a tap),
#: as a tunnel record has them; added in the twelfth round, never tuned on before it was first run
EXTRA_CATEGORIES = ("combined",)
#: the random stream of a combined record, apart from the nine categories' (their index 0-8)
COMBINED_STREAM = 99
#: seeds for development (tuning); the evaluation seeds are never used while tuning
DEV_SEEDS = range(1000, 1100)
#: a second development batch (the second round of tuning, on the classes the first one missed)
DEV2_SEEDS = range(2000, 2200)
#: the evaluation seeds of the first round: looked at once the first round was done (seen, not tuned on)
EVAL_SEEDS = range(90000, 90100)
#: confirmation seeds of the second round: used by no one before that round was done; its misses have
#: been looked at since (seen, not tuned on)
CONFIRM_SEEDS = range(7_000_000, 7_000_100)
#: a third development batch (the third round of tuning)
DEV3_SEEDS = range(3000, 3200)
#: confirmation seeds of the third round: used by no one before that round was done; its misses have
#: been looked at since (seen, not tuned on)
CONFIRM3_SEEDS = range(8_000_000, 8_000_100)
#: a fourth development batch (the fourth round of tuning)
DEV4_SEEDS = range(4000, 4200)
#: confirmation seeds of the fourth round: used by no one before that round was done; its misses have
#: been looked at since (seen, not tuned on)
CONFIRM4_SEEDS = range(11_000_000, 11_000_100)
#: a fifth development batch (the fifth round of tuning)
DEV5_SEEDS = range(5000, 5200)
#: confirmation seeds of the fifth round: used by no one before that round was done; its misses have
#: been looked at since (seen, not tuned on)
CONFIRM5_SEEDS = range(12_000_000, 12_000_100)
#: a sixth development batch (the sixth round of tuning)
DEV6_SEEDS = range(6000, 6200)
#: confirmation seeds of the sixth round: used by no one before that round was done; its misses have
#: been looked at since (seen, not tuned on, except the one change that CONFIRM7_SEEDS checks)
CONFIRM6_SEEDS = range(13_000_000, 13_000_100)
#: a fresh set for the one change made after CONFIRM6 was looked at (sixth round)
CONFIRM7_SEEDS = range(14_000_000, 14_000_100)
#: a seventh development batch (the seventh round of tuning)
DEV7_SEEDS = range(7000, 7200)
#: confirmation seeds of the seventh round: used once on the code before and once after that round
#: (seen since)
CONFIRM8_SEEDS = range(15_000_000, 15_000_100)
#: an eighth development batch (the eighth round of tuning)
DEV8_SEEDS = range(8000, 8200)
#: confirmation seeds of the eighth round: used once on the code before and once after that round
#: (seen since)
CONFIRM9_SEEDS = range(16_000_000, 16_000_100)
#: a ninth development batch (the ninth round of tuning)
DEV9_SEEDS = range(9000, 9200)
#: confirmation seeds of the ninth round: used once on the code before and once after that round
#: (seen since)
CONFIRM10_SEEDS = range(17_000_000, 17_000_100)
#: a tenth development batch (the tenth round of tuning)
DEV10_SEEDS = range(10_000, 10_200)
#: confirmation seeds of the tenth round: used once on the code before and once after that round
#: (seen since)
CONFIRM11_SEEDS = range(18_000_000, 18_000_100)
#: an eleventh development batch (the eleventh round of tuning)
DEV11_SEEDS = range(11_000, 11_200)
#: confirmation seeds of the eleventh round: used once on the code before and once after that round
#: (seen since)
CONFIRM12_SEEDS = range(19_000_000, 19_000_100)
#: a twelfth development batch (the twelfth round of tuning; apart from CONFIRM5's 12_000_000-)
DEV12_SEEDS = range(12_000, 12_200)
#: confirmation seeds of the twelfth round: used once on the code before and once after that round
CONFIRM13_SEEDS = range(20_000_000, 20_000_100)
SEED_SETS = {"dev": DEV_SEEDS, "dev2": DEV2_SEEDS, "dev3": DEV3_SEEDS, "dev4": DEV4_SEEDS, "eval": EVAL_SEEDS,
             "confirm": CONFIRM_SEEDS, "confirm3": CONFIRM3_SEEDS, "confirm4": CONFIRM4_SEEDS,
             "dev5": DEV5_SEEDS, "confirm5": CONFIRM5_SEEDS, "dev6": DEV6_SEEDS, "confirm6": CONFIRM6_SEEDS,
             "confirm7": CONFIRM7_SEEDS, "dev7": DEV7_SEEDS, "confirm8": CONFIRM8_SEEDS,
             "dev8": DEV8_SEEDS, "confirm9": CONFIRM9_SEEDS, "dev9": DEV9_SEEDS, "confirm10": CONFIRM10_SEEDS,
             "dev10": DEV10_SEEDS, "confirm11": CONFIRM11_SEEDS,
             "dev11": DEV11_SEEDS, "confirm12": CONFIRM12_SEEDS,
             "dev12": DEV12_SEEDS, "confirm13": CONFIRM13_SEEDS}


@dataclass(frozen=True, eq=False)
class Case:
    """One record of the set: category, excitation, the record, the bound of each true mode, and
    the keyword arguments ``identify`` gets besides the signals (rpm)."""

    category: str
    seed: int
    excitation: str
    record: SimRecord
    bounds: tuple
    kwargs: dict = field(default_factory=dict)
    traits: tuple = ()       # what the record stresses: the category, or a combined record's 2-4 of them

    @property
    def free_decay(self) -> bool:
        return self.excitation == "free_decay"


@dataclass(frozen=True)
class ModeScore:
    frequency_hz: float
    damping_ratio: float
    whirl: str
    bound: float
    found: bool
    error: float            # identified minus true damping ratio (nan if not found)
    tolerance: float
    ratio: float            # |error| / bound
    sign_ok: bool
    whirl_ok: bool
    required: bool = True    # determinable from the record: bound < 0.25 max(|zeta|, 0.5 %)
    #: the damping std the identification reported for the paired mode (nan if not found or not given)
    reported_std: float = math.nan

    @property
    def std_z(self) -> float:
        """The error over the std the identification reported: what the interlock trusts. A calibrated
        std gives a standard normal here (rms 1, 95 % within 2); nan without a finite positive std."""
        if not (self.found and self.reported_std > 0 and math.isfinite(self.reported_std)):
            return math.nan
        return self.error / self.reported_std

    @property
    def ok(self) -> bool:
        if not self.found:
            return not self.required
        return abs(self.error) <= self.tolerance and self.sign_ok and self.whirl_ok


@dataclass(frozen=True)
class CaseScore:
    case: Case
    modes: tuple
    spurious: tuple         # (frequency_hz, damping_ratio) of identified modes in 1-6 Hz that are not true modes

    @property
    def ok(self) -> bool:
        return all(m.ok for m in self.modes) and not self.spurious


def _whirl_pair(rng, traits: frozenset):
    fb = rng.uniform(1.6, 2.6)
    ff = rng.uniform(max(3.2, 1.45 * fb), 4.6)
    zb = float(np.exp(rng.uniform(np.log(0.002), np.log(0.015))))
    zf = float(np.exp(rng.uniform(np.log(0.015), np.log(0.06))))
    if "low_negative_damping" in traits:
        zb = float(rng.choice([-0.01, -0.005, -0.002, -0.0005, 0.0005, 0.001, 0.002, 0.005]))
    if "close_modes" in traits and rng.uniform() < 0.5:
        ff = fb * rng.uniform(1.15, 1.3)   # low rotor speed: the gyroscopic split is small
    return (fb, zb), (ff, zf)


def _system(rng, traits: frozenset) -> LinearPylon:
    b, f = _whirl_pair(rng, traits)
    aniso = rng.choice([-1, 1]) * rng.uniform(0.1, 0.35) if "non_circular" in traits else rng.uniform(-0.03, 0.03)
    sysm = LinearPylon.whirl(b, f, anisotropy=float(aniso))
    if "close_modes" in traits and f[0] > 1.4 * b[0]:
        sysm = sysm.with_planar_mode(b[0] * (1 + rng.choice([-1, 1]) * rng.uniform(0.03, 0.08)),
                                     float(rng.uniform(0.005, 0.02)), float(rng.uniform(0.02, 0.06)))
    return sysm


def _excitation(rng, traits: frozenset, zb: float) -> str:
    # a growing mode is recorded alone or after a tap, never with a tap on top (its growth would hide it)
    growing = "low_negative_damping" in traits and zb < 0
    if "tap_on_ambient" in traits and not growing:
        return "tap_on_ambient"
    if "coloured_forcing" in traits and not growing:
        return str(rng.choice(["ambient", "tap_on_ambient"]))
    if growing:
        return str(rng.choice(["free_decay", "ambient"]))
    return str(rng.choice(["free_decay", "ambient", "tap_on_ambient"]))


def _forcing(rng, traits: frozenset, excitation: str) -> Forcing:
    if excitation == "free_decay":
        return Forcing(psd=0.0, spectrum="none")
    if "coloured_forcing" in traits:
        # accelerations of a bump-forced record have no bound here: the bump filter's direct term reaches
        # the accelerometer as white feed-through, and the residue form of that spectrum
        # (bounds._stationary_blocks) is not positive definite (eigenvalues to -1e-4 of the largest on
        # combined seed 12000); a combined record in accelerations gets the low-pass turbulence
        if rng.uniform() < 0.5 or "acceleration" in traits:
            return Forcing(psd=1e-6, spectrum="lowpass", corner_hz=float(rng.uniform(0.8, 4.0)))
        return Forcing(psd=1e-6, spectrum="bump", bump_hz=float(rng.uniform(1.5, 4.5)),
                       bump_damping=float(rng.uniform(0.08, 0.2)), bump_gain=float(rng.uniform(2.0, 5.0)))
    if "acceleration" in traits and rng.uniform() < 0.5:
        return Forcing(psd=1e-6, spectrum="lowpass", corner_hz=3.2)   # the twin's turbulence time scale
    return Forcing(psd=1e-6)


def _record_shape(rng, traits: frozenset, excitation: str, zb: float) -> tuple[float, float]:
    """(fs [Hz], duration [s])."""
    fs = 200.0
    dur = float(rng.choice([60.0, 120.0])) if excitation == "free_decay" else float(rng.choice([120.0, 300.0]))
    if "record_length" in traits:
        dur = float(np.exp(rng.uniform(np.log(30.0), np.log(600.0))))
    if "sample_rate" in traits:
        fs = float(rng.choice([200.0, 500.0, 1000.0, 2000.0]))
        dur = min(dur, 150000 / fs)
    if "low_negative_damping" in traits and zb < 0:
        dur = min(dur, 5.0 / (abs(zb) * 2 * math.pi * 2.6))   # at most e^5 of growth
        dur = max(dur, 30.0)
    return fs, dur


def _lines(rng, traits: frozenset, fs: float) -> Lines:
    if "rotor_lines_drift" not in traits:
        rpm = 2000.0
        orders = ((1, 0.3), (3, 0.2)) if fs > 250 else ((1, 0.3),)
        return Lines(rpm=rpm, orders=orders, offsets=(0.5, -0.3))
    rpm = float(rng.choice([float(rng.uniform(150, 350)), float(rng.uniform(1800, 2400))]))
    orders = tuple((o, float(rng.uniform(0.1, 1.5))) for o in (1, 2, 3, 6) if o * rpm / 60 < 0.45 * fs)
    other = tuple((float(rng.uniform(1.0, 6.0)), float(rng.uniform(0.1, 0.8))) for _ in range(int(rng.integers(1, 3))))
    return Lines(rpm=rpm, rpm_drift=float(rng.uniform(0.002, 0.01)), orders=orders, other=other,
                 sensor_drift=float(rng.uniform(0.5, 3.0)), offsets=(0.5, -0.3))


def make_case(category: str, seed: int) -> Case:
    """The case of this category drawn from ``seed`` (module docstring), with its bounds."""
    if category in CATEGORIES:
        rng = np.random.default_rng([seed, CATEGORIES.index(category)])
        traits = frozenset((category,))
    elif category == "combined":
        rng = np.random.default_rng([seed, COMBINED_STREAM])
        traits = frozenset(str(c) for c in rng.choice(CATEGORIES, size=int(rng.integers(2, 5)), replace=False))
    else:
        raise ValueError(f"category must be one of {CATEGORIES + EXTRA_CATEGORIES}, got {category!r}")
    sysm = _system(rng, traits)
    zb = sysm.modes()[0].damping_ratio
    excitation = _excitation(rng, traits, zb)
    forcing = _forcing(rng, traits, excitation)
    fs, dur = _record_shape(rng, traits, excitation, zb)
    kind = "acceleration" if "acceleration" in traits else "displacement"
    lines = _lines(rng, traits, fs)
    snr = float(rng.uniform(25.0, 40.0))
    taps: list[Tap] = []
    if excitation != "ambient":
        early = rng.uniform() < 0.3
        t_tap = float(rng.uniform(0.0, 0.5)) if early else float(rng.uniform(0.1, 0.4) * dur)
        direction = np.array([1.0, rng.uniform(-1.0, 1.0)])
        if excitation == "free_decay" and rng.uniform() < 0.3:
            taps = [Tap(t_tap if early else 0.0, tuple(0.01 * direction), release=True)]
        else:
            taps = [Tap(t_tap, tuple(0.01 * direction), duration_s=float(rng.uniform(0.005, 0.02)))]
    if excitation != "tap_on_ambient":
        rec = simulate(sysm, kind=kind, fs_hz=fs, duration_s=dur, forcing=forcing, taps=taps, snr_db=snr,
                       lines=lines, seed=int(rng.integers(2**31)))
    else:
        # scale the tap to 5-20 times the ambient response RMS: simulate the ambient alone, then the tap
        ratio = float(rng.uniform(5.0, 20.0))
        amb = simulate(sysm, kind=kind, fs_hz=fs, duration_s=dur, forcing=forcing, snr_db=snr, lines=lines,
                       seed=int(rng.integers(2**31)))
        tap = simulate(sysm, kind=kind, fs_hz=fs, duration_s=dur, forcing=Forcing(psd=0.0, spectrum="none"),
                       taps=taps, snr_db=200.0, lines=Lines(), seed=0)
        i0 = int(taps[0].time_s * fs)
        tap_rms = np.sqrt(np.mean(tap.clean[:, i0:i0 + int(5 * fs)] ** 2, axis=1))
        gain = ratio * float(np.sqrt(np.mean(amb.clean**2))) / float(np.sqrt(np.mean(tap_rms**2)))
        unit = CHANNEL_UNITS[kind]
        sig = {k: amb.signals[k] + gain * tap.clean[i] for i, k in enumerate((f"pitch_{unit}", f"yaw_{unit}"))}
        rec = SimRecord(amb.t_s, sig, amb.rpm, kind, amb.modes, sysm, forcing, tuple(taps), fs, amb.noise_std, snr,
                        lines, amb.unstable_amplitudes,
                        [(t0, [tuple(gain * np.asarray(a)) for a in amps]) for t0, amps in tap.tap_amplitudes],
                        amb.clean + gain * tap.clean)
    bounds = tuple(record_bounds(rec))
    kwargs = {"rpm": rec.rpm} if rec.rpm is not None else {}
    return Case(category, int(seed), excitation, rec, bounds, kwargs, tuple(sorted(traits)))


def score(case: Case, modes) -> CaseScore:
    """Score the identified ``modes`` (objects with frequency_hz, damping_ratio, whirl) of a case.

    True and identified modes are paired by an optimal assignment on the frequency difference
    over its tolerance (plus the damping difference over its), pairs beyond the frequency
    tolerance left unpaired.
    """
    from scipy.optimize import linear_sum_assignment

    modes = list(modes)
    true = list(zip(case.record.modes, case.bounds))
    tol_f = [max(0.02 * tm.frequency_hz, 5 * b.frequency_std_hz) for tm, b in true]
    tol_z = [max(3 * b.damping_ratio_std, 0.05 * abs(tm.damping_ratio), 2e-4) if case.free_decay
             else max(4 * b.damping_ratio_std, 2e-4) for tm, b in true]
    pair: dict[int, int] = {}
    if modes:
        cost = np.full((len(true), len(modes)), 1e6)
        for i, (tm, _b) in enumerate(true):
            for j, m in enumerate(modes):
                df = abs(m.frequency_hz - tm.frequency_hz) / tol_f[i]
                if df <= 1:
                    cost[i, j] = df + min(abs(m.damping_ratio - tm.damping_ratio) / tol_z[i], 10.0)
        for i, j in zip(*linear_sum_assignment(cost)):
            if cost[i, j] < 1e6:
                pair[i] = j
    out = []
    for i, (tm, b) in enumerate(true):
        zb = b.damping_ratio_std
        required = zb < 0.25 * max(abs(tm.damping_ratio), 0.005)
        if i not in pair:
            out.append(ModeScore(tm.frequency_hz, tm.damping_ratio, tm.whirl, zb, False, math.nan, tol_z[i], math.nan,
                                 False, False, required))
            continue
        m = modes[pair[i]]
        err = float(m.damping_ratio - tm.damping_ratio)
        decidable = abs(tm.damping_ratio) > max(3 * zb, 2e-4)
        sign_ok = (not decidable) or (np.sign(m.damping_ratio) == np.sign(tm.damping_ratio))
        std = getattr(m, "damping_ratio_std", None)
        out.append(ModeScore(tm.frequency_hz, tm.damping_ratio, tm.whirl, zb, True, err, tol_z[i],
                             abs(err) / zb if zb > 0 else math.inf, bool(sign_ok), m.whirl == tm.whirl, required,
                             math.nan if std is None else float(std)))
    used = set(pair.values())
    spurious = tuple((float(m.frequency_hz), float(m.damping_ratio)) for j, m in enumerate(modes)
                     if j not in used and 1.0 <= m.frequency_hz <= 6.0)
    return CaseScore(case, tuple(out), spurious)


@dataclass(frozen=True)
class CategorySummary:
    """One category of a scored set: cases, passes, and the damping error over its bound."""

    category: str
    n_cases: int
    n_ok: int
    ratios: tuple          # |error| / bound of every found mode
    free_decay_ratios: tuple
    ambient_ratios: tuple  # ambient and tap-on-ambient
    missed: int            # required modes not found
    spurious: int
    wrong_sign: int
    wrong_whirl: int
    failures: tuple        # (seed, excitation) of the cases that failed
    free_decay_std_z: tuple = ()   # error over the reported std of every found mode with a std
    ambient_std_z: tuple = ()

    def to_dict(self) -> dict:
        def stats(r):
            r = np.asarray(r, float)
            if r.size == 0:
                return None
            return {"n": int(r.size), "median": float(np.median(r)), "p90": float(np.percentile(r, 90)),
                    "max": float(r.max())}

        return {"cases": self.n_cases, "ok": self.n_ok, "error_over_bound": stats(self.ratios),
                "free_decay_error_over_bound": stats(self.free_decay_ratios),
                "ambient_error_over_bound": stats(self.ambient_ratios),
                "free_decay_error_over_reported_std": std_calibration(self.free_decay_std_z),
                "ambient_error_over_reported_std": std_calibration(self.ambient_std_z), "missed_modes": self.missed,
                "spurious_modes": self.spurious, "wrong_sign": self.wrong_sign, "wrong_whirl": self.wrong_whirl,
                "failures": [list(f) for f in self.failures]}


def std_calibration(z) -> dict | None:
    """How honest the reported stds are, from errors over their reported std ``z``: the rms (1 when
    calibrated), the median of ``|z|`` (0.674), the share within 2 (0.954) and beyond 3 (0.0027), and the
    mean (0 without bias). A robust figure beside the rms: one gross miss makes the rms, not the std."""
    z = np.asarray([v for v in z if math.isfinite(v)], float)
    if z.size == 0:
        return None
    a = np.abs(z)
    return {"n": int(z.size), "rms": float(np.sqrt(np.mean(z**2))), "median_abs": float(np.median(a)),
            "within_2": float(np.mean(a <= 2.0)), "beyond_3": float(np.mean(a > 3.0)), "mean": float(np.mean(z))}


def summarise(scores) -> dict[str, CategorySummary]:
    """Per-category summary of :class:`CaseScore` objects."""
    out = {}
    for cat in CATEGORIES + EXTRA_CATEGORIES:
        sc = [s for s in scores if s.case.category == cat]
        if not sc:
            continue
        fr = [m.ratio for s in sc if s.case.free_decay for m in s.modes if m.found]
        ar = [m.ratio for s in sc if not s.case.free_decay for m in s.modes if m.found]
        out[cat] = CategorySummary(
            cat, len(sc), sum(s.ok for s in sc), tuple(fr + ar), tuple(fr), tuple(ar),
            sum(1 for s in sc for m in s.modes if m.required and not m.found), sum(len(s.spurious) for s in sc),
            sum(1 for s in sc for m in s.modes if m.found and not m.sign_ok),
            sum(1 for s in sc for m in s.modes if m.found and not m.whirl_ok),
            tuple((s.case.seed, s.case.excitation) for s in sc if not s.ok),
            tuple(m.std_z for s in sc if s.case.free_decay for m in s.modes if m.found),
            tuple(m.std_z for s in sc if not s.case.free_decay for m in s.modes if m.found))
    return out


def evaluate(seeds_per_category: int, *, seeds=EVAL_SEEDS, categories=CATEGORIES, identify_fn=None) -> list[CaseScore]:
    """Generate, identify and score ``seeds_per_category`` cases of each category."""
    if identify_fn is None:
        from .identify import identify as identify_fn
    out = []
    for cat in categories:
        for seed in list(seeds)[:seeds_per_category]:
            case = make_case(cat, seed)
            try:
                modes = identify_fn(case.record.t_s, case.record.signals, **case.kwargs).modes
            except ValueError:
                modes = ()
            out.append(score(case, modes))
    return out
