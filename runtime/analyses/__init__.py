"""Analyses built on the loop: campaigns over the uncertainty box, the bound checks and fits,
the rigid baseline, float against double, the gain search and the hardware frontier.

Nothing on the loop path (library, resolve, simulate, metrics, outputs) imports
from here; each module here imports from it.

- :mod:`~runtime.analyses.draws`: one Monte Carlo draw, its parameters and its row;
- :mod:`~runtime.analyses.cluster`: the Dask client draws run on;
- :mod:`~runtime.analyses.sweep`: a campaign's table and summary (``sweep``);
- :mod:`~runtime.analyses.sweep_figures`: its figures;
- :mod:`~runtime.analyses.bounds`: were the rho upper bounds? (``bounds``);
- :mod:`~runtime.analyses.suggest`: bounds fitted to draws (``suggest-bounds``);
- :mod:`~runtime.analyses.baseline`: the rigid-joint baseline (``sweep --compare rigid``);
- :mod:`~runtime.analyses.precision`: float against double (``precision``);
- :mod:`~runtime.analyses.autotune`: the gain search (``tune``);
- :mod:`~runtime.analyses.frontier`: where the targets stop being met (``frontier``).
"""
