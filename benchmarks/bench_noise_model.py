"""How often the noise model's interval holds the truth, and how high the old slope reading of ARW is:
the twin's noise (NoiseModel.simulate, 1 arcsec pulses) over many seeds, two record sets.

    .venv/bin/python benchmarks/bench_noise_model.py [seeds]
"""

import math
import sys
import time

import numpy as np

from compensation.allan import AllanDeviation, oadev, octave_factors
from compensation.metrics import angle_random_walk
from compensation.noise import NoiseModel
from compensation.noise_model import expected_avar, fit_noise

TWIN = NoiseModel(0.003, ((0.003, 100.0), (0.003, 1000.0), (0.003, 10000.0)), 1.0)
CASES = {"one 200000 s record": (200_000, 1), "eight 1800 s dwells (4+4)": (1800, 8)}


def truth(n: int, records: int) -> dict[str, float]:
    """The terms a noise-free record set with the twin's Allan variance gives (B: what its Gauss-Markov
    terms amount to over these taus); Q and N are the twin's own."""
    m = octave_factors(n).astype(float)
    ad = AllanDeviation(m, np.sqrt(expected_avar(TWIN, m)), n + 1 - 2 * m.astype(np.int64))
    fit = fit_noise([ad] * records, 1.0, 1.0)
    return {"quantization_arcsec": 1.0 / math.sqrt(12.0), "arw_deg_per_rt_h": TWIN.arw_dpsh,
            "bias_instability_deg_per_h": fit["bias_instability_deg_per_h"].value}


def main(seeds: int = 50) -> None:
    print(f"twin noise: N {TWIN.arw_dpsh} deg/sqrt(h), Q {1 / math.sqrt(12):.4f} arcsec, "
          f"NoiseModel.bias_instability_dph {TWIN.bias_instability_dph:.5f} deg/h")
    for label, (n, records) in CASES.items():
        known = truth(n, records)
        held = {k: 0 for k in known}
        resolved = {k: 0 for k in known}
        slope, fitted, t_fit = [], [], 0.0
        for seed in range(seeds):
            rates = TWIN.simulate(n, 1.0, np.random.default_rng(seed), trials=records)
            ads = [oadev(r) for r in rates]
            t = time.perf_counter()
            fit = fit_noise(ads, 1.0, 1.0)
            t_fit += time.perf_counter() - t
            slope += [angle_random_walk(ad) for ad in ads]
            fitted.append(fit["arw_deg_per_rt_h"].value)
            for key, value in known.items():
                e = fit[key]
                resolved[key] += e.resolved
                held[key] += e.resolved and abs(e.value - value) <= e.u_k2
        print(f"\n{label}, {seeds} seeds, fit {1e3 * t_fit / seeds:.1f} ms each")
        for key, value in known.items():
            print(f"  {key:28s} truth {value:.5g}: resolved {resolved[key]}/{seeds}, "
                  f"within U {held[key]}/{seeds}")
        print(f"  ARW fitted mean {np.mean(fitted):.5f} ({100 * (np.mean(fitted) / TWIN.arw_dpsh - 1):+.1f} %); "
              f"old -1/2 slope reading at 1 s mean {np.nanmean(slope):.5f} "
              f"({100 * (np.nanmean(slope) / TWIN.arw_dpsh - 1):+.1f} %) per record")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 50)
