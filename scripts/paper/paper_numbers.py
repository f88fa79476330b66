"""The paper's own numbers (James & Pai, ACM TOG 22(1), 2003), as restated in docs/algorithms.md §11.

These are the only numbers the paper scripts do not read from files the run wrote; every one is
printed labelled "paper" beside ours. Timings: Pentium III 450 MHz, 256 MB, Sun JDK 1.2.2
(about 51 MFlop/s on 3x3 blocked matrix-vector products, paper §10.1).
"""

MACHINE = "Pentium III 450 MHz, 256 MB, Windows 98, Sun JDK 1.2.2 (about 51 MFlop/s; Rabbit 4 precomputed on an 8-way machine)"

# Table I: tetra (estimated), faces, vertices n, free domain, new free vertices per level, dense MB (float32).
TABLE1 = {
    "Rabbit 2": dict(tetra=872, faces=320, vertices=162, free=133, per_level=[9, 25, 99], dense_mb=0.64),
    "Rabbit 3": dict(tetra=6903, faces=1280, vertices=642, free=537, per_level=[9, 26, 101, 401], dense_mb=10),
    "Rabbit 4": dict(tetra=54475, faces=5120, vertices=2562, free=2145, per_level=[9, 26, 100, 404, 1606], dense_mb=166),
    "Dragon 3": dict(tetra=176702, faces=19840, vertices=9920, free=7953, per_level=[123, 372, 1495, 5963], dense_mb=2277),
}

# Table II: BEM precomputation of the free columns, and the point-contact solve (Sim, ms).
TABLE2 = {
    "Rabbit 2": dict(precompute="1.8 min", precompute_s=108.0, sim_ms=0.07),
    "Rabbit 3": dict(precompute="40 min", precompute_s=2400.0, sim_ms=0.33),
    "Rabbit 4": dict(precompute="9 hours (8 processors)", precompute_s=9 * 3600.0, sim_ms=1.3),
}

# Table III: selective reconstruction, µs per 3x3 block, by the number of levels reconstructed (Linear wavelets).
TABLE3 = {2: 8.0, 3: 20.0, 4: 36.0}

# Fig. 13 / 14: Rabbit 4, lifted Linear: compression at three thresholds (166 MB to 2.6 MB at 0.2).
FIG14_RABBIT4 = {0.01: 8.4, 0.05: 25.0, 0.2: 68.0}
# Rabbit 2 at eps = 0.10: 4444 of 17689 free-free blocks kept; hierarchical once / twice coarsened: 1599, 671.
RABBIT2_EPS010 = dict(kept=4444, dense=17689, hier=[1599, 671])
# Fig. 17: Rabbit 3 (537-vertex domain): dense summation 0.19 ms per GF column; lifted Linear inverse transform 0.38 ms.
FIG17 = dict(dense_ms=0.19, inverse_fwt_ms=0.38, domain=537)
# Fig. 20-21: Dragon 3, hierarchical GFs at level 0 (123 columns): about 100x at 5% RMS error.
DRAGON_HIER = dict(columns=123, compression=100.0, rms=0.05)

# Which paper row each of our models is compared with (same model, or the same vertex count).
PAPER_ROW = {
    "rabbit2": "Rabbit 2", "rabbit3": "Rabbit 3", "rabbit4": "Rabbit 4", "dragon3": "Dragon 3",
    "icosahedron2": "Rabbit 2", "icosahedron": "Rabbit 3", "icosahedron4": "Rabbit 4",
}
