"""The summary table of the paper's claims, each with its verdict from the sections' findings."""

from __future__ import annotations

from dataclasses import dataclass

from .base import OBSERVER_TOLERANCE_PERCENT, ToDict
from .stability import StabilityFindings
from .tracking import TrackingFindings

__all__ = ["Claim", "claims"]


@dataclass(frozen=True)
class Claim(ToDict):
    """One of the paper's claims with the report's verdict.

    holds : True, False, or None (not decided: not comparable or not computed); verdict : the short word shown;
    quantity, value, unit : the number that decides it; evidence : "section.md#anchor", where the number
    stands with its definition, printed with `fmt` as there.

    Parameters
    ----------
    claim : str
    holds : bool or None
    verdict : str
    quantity : str
    value : float or None
    unit : str
    evidence : str
    fmt : str
        How the value is printed, as the linked section prints it.
    """

    claim: str
    holds: bool | None
    verdict: str
    quantity: str
    value: float | None
    unit: str
    evidence: str
    fmt: str = "{:.3g}"


def claims(stability: StabilityFindings | None, tracking: TrackingFindings | None) -> tuple:
    """The summary table of the paper's claims (Eq. 39 spectrum, asymptotic stability, robustness to the +20 %
    plant, chattering elimination, the observer, Table 5 ranking, Table 5 values), in that order.

    Parameters
    ----------
    stability : StabilityFindings or None
        None: the section was not computed.
    tracking : TrackingFindings or None

    Returns
    -------
    tuple of Claim
    """
    out = []
    missing = "not computed in this run"
    if stability is not None:
        s = stability
        out.append(Claim("Eq. (39): the error system's spectrum is the three factors' roots", s.eq39_confirmed,
                         "confirmed" if s.eq39_confirmed else "not confirmed",
                         f"every eigenvalue within its multiplicity-aware tolerance (at most {s.eq39_tolerance_1_s:.1e} "
                         "1/s)" if s.eq39_confirmed else "largest eigenvalue error",
                         None if s.eq39_confirmed else s.eq39_max_error_1_s, "" if s.eq39_confirmed else "1/s",
                         "stability.md#eq-39-checked-numerically"))
        out.append(Claim("The closed loop is asymptotically stable", s.asymptotic,
                         "holds" if s.asymptotic else "marginal only", "rightmost eigenvalue of Eq. (39)",
                         s.eq39_rightmost_real_1_s, "1/s", "stability.md#what-the-spectrum-means-an-eigenvalue-at-0"))
        out.append(Claim("Robust to the +20 % plant (the SMC + UDE design with its b)", s.paper_loop_robust,
                         "holds" if s.paper_loop_robust else "fails",
                         "rightmost real part of the coupled loop on the +20 % robot",
                         s.paper_loop_deciding_real_1_s, "1/s", "stability.md#the-coupled-robot", fmt="{:.4g}"))
    else:
        out += [Claim(c, None, missing, "", None, "", "stability.md") for c in
                ("Eq. (39): the error system's spectrum is the three factors' roots",
                 "The closed loop is asymptotically stable", "Robust to the +20 % plant (the SMC + UDE design with its b)")]
    if tracking is not None:
        t = tracking
        absent = "not decided: no design of this kind is given"
        if t.chattering_smc_ude_Nm is not None and t.chattering_smc_Nm is not None:
            chat = t.chattering_smc_ude_Nm < t.chattering_smc_Nm
            out.append(Claim("SMC + UDE removes the chattering of SMC", chat, "holds" if chat else "fails",
                             f"total variation of tau, SMC + UDE (SMC: {t.chattering_smc_Nm:.4g} N m)",
                             t.chattering_smc_ude_Nm, "N m", "tracking.md#other-measures", fmt="{:.4g}"))
        else:
            out.append(Claim("SMC + UDE removes the chattering of SMC", None, absent, "", None, "",
                             "tracking.md#other-measures"))
        if t.observer_error_percent is not None:
            obs = t.observer_error_percent < OBSERVER_TOLERANCE_PERCENT
            out.append(Claim("The observer recovers the joint rates", obs, "holds" if obs else "fails",
                             f"largest rate error in % of the largest reference rate (holds below "
                             f"{OBSERVER_TOLERANCE_PERCENT:g} %)", t.observer_error_percent, "%",
                             "tracking.md#the-observer"))
        else:
            out.append(Claim("The observer recovers the joint rates", None, absent, "", None, "",
                             "tracking.md#the-observer"))
        if t.ranking_claim_holds is not None:
            out.append(Claim("Table 5 ranking: SMC + UDE best on every joint", t.ranking_claim_holds,
                             "holds" if t.ranking_claim_holds else "fails",
                             f"joints won by SMC + UDE (of {t.n_joints})", float(t.smc_ude_joints_won), "joints",
                             "tracking.md#does-smc--ude-beat-the-baselines"))
        else:
            out.append(Claim("Table 5 ranking: SMC + UDE best on every joint", None, absent, "", None, "",
                             "tracking.md#does-smc--ude-beat-the-baselines"))
        if t.paper_configuration and "smc-ude" in t.roles:
            out.append(Claim("Table 5 values", t.values_reproduced,
                             "reproduced" if t.values_reproduced else "not reproduced",
                             "largest SMC + UDE entry of this run (paper: "
                             f"{max(t.paper_table5_percent[t.roles['smc-ude']]):.2f} %)",
                             t.outcomes[t.roles["smc-ude"]].largest_percent, "%", "tracking.md#table-5-100-maxe_i--a_i-"))
        else:
            out.append(Claim("Table 5 values", None, "not comparable", t.not_comparable_reason, None, "",
                             "tracking.md#table-5-100-maxe_i--a_i-"))
    else:
        out += [Claim(c, None, missing, "", None, "", "tracking.md") for c in
                ("SMC + UDE removes the chattering of SMC", "The observer recovers the joint rates",
                 "Table 5 ranking: SMC + UDE best on every joint", "Table 5 values")]
    return tuple(out)
