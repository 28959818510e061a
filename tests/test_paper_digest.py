"""The paper's runs stay bit for bit what they were: a digest of each recorded trajectory.

The digests were taken on commit d13adb9 (the last commit before the layering of issue 17)
on the development machine (x86_64, numba 0.68, glibc's libm): every built-in law on the
letter's scenario (10 s at dt = 1e-4) with the printed and the Euler-Lagrange two-link
model. A refactoring that moves code must leave every bit of t, q, q', tau_n, w, rho, the
law's state and the final state where it was. (The digest depends on the machine's libm and
on numba's code generation: on another machine a mismatch with an otherwise passing suite
means that, not a bug; the agreement tests bound the values themselves.) A law whose shipped
gains were tuned since runs here with the gains of that commit (``DIGEST_GAINS``): the
digest checks the engine's bits, not the choice of gains.
"""

import hashlib

import numpy as np
import pytest

import manipctl

DIGESTS = {
    "printed/ftnhc-ppc":
        ("254bd5d49a8c4d14ae617509143353e062899856b098e5ec055fa43d5f86cc4d", "ok"),
    "printed/ftnhc":
        ("76eb24e04a9e8977434c431e068b09356d701421351fe0e2a03b58a3f9ea3ee8", "left_funnel"),
    "printed/hinf-chen1994":
        ("538152df1f40070fdcbac164d79987e26acae67a61a1c230d09096f2e3328b82", "left_funnel"),
    "printed/ntsm-feng2002":
        ("485f5db0656ec88a28e6d6801be845fe9e19a1bcc4e1a3c31b902e811a82053c", "ok"),
    "printed/atntsm":
        ("145795909492257a6594544457b3e088e93b4d4aa4dd9681d10b5820da52023f", "ok"),
    "printed/fast-tsm-yu2005":
        ("eca40155985f246cd8e85a5294dc7225a85dc9956ea39771f3688033e7908487", "left_funnel"),
    "printed/nftsm-yang2011":
        ("0d3e35148001e5565c9573d81ef26815e21d370d19923b5d645fcd5a6a77fffd", "left_funnel"),
    "printed/ppc-br2014":
        ("3cf4916e14c3a13d77b1210300a74067d28c016604b880b90256fb184b1a773f", "ok"),
    "printed/ctc":
        ("0a91576c3c99c605067e6818290626f96724ca1c064a773bc533153d7b58a698", "left_funnel"),
    "printed/ftnhc-ppc-guarded":
        ("46c2098ce50f7c970dc8613e8a04ce34898394416d8538a820b3db4d2f72f4e1", "ok"),
    "lagrange/ftnhc-ppc":
        ("1dc8edafb15fe46fbd5490c8340b6bb90d272e416c9ff8f77888d5d04f3b3b00", "ok"),
    "lagrange/ftnhc":
        ("f2365b1b3893eeecf2596729d0a3495e5088141642675b1916f78ab3b78e6209", "left_funnel"),
    "lagrange/hinf-chen1994":
        ("47b3cdd4109afba8e10a14482d2c1022a224d5eb103c93d08dd6dbab720f8985", "left_funnel"),
    "lagrange/ntsm-feng2002":
        ("016bfe728646864446c4c56ffd406f23fd1345716af1535be085d6763b3094d7", "ok"),
    "lagrange/atntsm":
        ("13f04abfc0b6503e05035a25f343ad40a0832be0429fe17b022fc3ccd0eec904", "ok"),
    "lagrange/fast-tsm-yu2005":
        ("7579bc8a258a27b19d0e64267944cb154231a67c019ff01fcc5fbdaa64c228b4", "left_funnel"),
    "lagrange/nftsm-yang2011":
        ("6275ee27d97227ee2cf3223b6db17ca09106e6ac18bd8c3300540ee9add7b008", "left_funnel"),
    "lagrange/ppc-br2014":
        ("485e5b61aef09c21a61745ef2c807a2320a97d95c52aece27ba4a1640aa8434c", "ok"),
    "lagrange/ctc":
        ("a57bb9126d73ab73d14f57005285215196337a756df3eba40b89ea55aeb1b9e5", "left_funnel"),
    "lagrange/ftnhc-ppc-guarded":
        ("e8419f9587a34626c589474bfbf7ba11480dff92541911a7f85f82e532ca088b", "left_funnel"),
}


#: the gains of the digests' commit, for every law the tuning may change (the digest checks
#: the engine's bits, not the shipped gains: a re-tune moves nothing here)
_SURFACE = {"p": 5, "q": 3, "b": 8.0, "k": 5.0, "b0": 6.749, "b1": 0.0, "b2": 0.08494}
_LETTER = {"alpha": 0.95, "w1": 1.0, "w2": 1.0, "gamma": 0.8, "beta": 0.001, "k0": 3.0,
           "k1": 0.7, "k2": 0.7}
DIGEST_GAINS = {"ntsm-feng2002": {**_SURFACE, "phi": 0.0005},
                "atntsm": {**_SURFACE, "epsilon": 0.0005},
                "ftnhc": _LETTER,
                "hinf-chen1994": {"gamma": 0.8, "r_fraction": 0.02, "q1": 1.0, "q2": 2.0},
                "nftsm-yang2011": {"k1": 1.0, "k2": 0.1, "g1": 2.0, "g2": 1.5, "K1": 1.0,
                                   "K2": 20.0, "r": 0.5},
                "ppc-br2014": {"k1": 0.8, "k2": 100.0, "rho2_0": 1.0, "rho2_inf": 0.01,
                               "l2": 10.0},
                "ctc": {"kp": 16.0, "kd": 8.0},
                "fast-tsm-yu2005": {"C1": 2.0, "C2": 1.0, "r": 0.5, "mu": 0.01, "K1": 3.0,
                                    "K2": 5.0, "rho": 0.5}}


def digest(result) -> str:
    h = hashlib.sha256()
    for a in (result.t, result.q, result.dq, result.tau, result.w, result.rho, result.state,
              result.final_state):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def scenarios():
    return {model: manipctl.load_scenario("paper", [f"plant.model={model}"])
            for model in ("printed", "lagrange")}


@pytest.mark.parametrize("key", list(DIGESTS))
def test_the_paper_run_is_bit_identical(scenarios, key):
    model, law = key.split("/")
    sc = scenarios[model].with_overrides(
        [f"controllers.{law}.{k}={v!r}" for k, v in DIGEST_GAINS.get(law, {}).items()])
    result = manipctl.simulate(sc, law)
    expected, status = DIGESTS[key]
    assert result.status == status
    assert digest(result) == expected, f"{key}: the trajectory moved"


def test_the_digest_sees_one_bit(scenarios):
    """The check can fail: one ulp in one recorded value changes the digest."""
    result = manipctl.simulate(scenarios["printed"], "ftnhc-ppc")
    assert digest(result) == DIGESTS["printed/ftnhc-ppc"][0]
    result.q[-1, 1] = np.nextafter(result.q[-1, 1], np.inf)
    assert digest(result) != DIGESTS["printed/ftnhc-ppc"][0]
